"""Entry point of the frozen desktop build."""

import multiprocessing
import sys

from app.cli import main

if __name__ == "__main__":
    multiprocessing.freeze_support()  # `barnlab batch` spawns worker processes of this program
    sys.exit(main())
