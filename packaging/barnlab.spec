# PyInstaller spec: one-folder build of barnlab for Linux x86-64 (run via packaging/build.sh).
from pathlib import Path

from PyInstaller.utils.hooks import collect_data_files, collect_dynamic_libs, collect_submodules

root = Path(SPECPATH).parent
hidden = (collect_submodules("app") + collect_submodules("labeling") + collect_submodules("reconstruction")
          + collect_submodules("open3d") + ["pyvistaqt", "vtkmodules.all", "pycocotools._mask"])
datas = ([(str(root / "assets"), "assets")] + collect_data_files("open3d") + collect_data_files("onnxruntime")
         + collect_data_files("pyvista"))
binaries = collect_dynamic_libs("open3d") + collect_dynamic_libs("onnxruntime")

a = Analysis([str(root / "packaging" / "entry.py")], pathex=[str(root)], binaries=binaries, datas=datas,
             hiddenimports=hidden, excludes=["tkinter", "IPython", "jupyter", "notebook", "dash", "plotly",
                                             "matplotlib.tests", "pytest"],
             noarchive=False)
pyz = PYZ(a.pure)
exe = EXE(pyz, a.scripts, [], exclude_binaries=True, name="barnlab", console=True,
          icon=str(root / "assets" / "barnlab.png"))
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="barnlab")
