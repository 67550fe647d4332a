"""Runtime hook of the desktop build: Open3D without its Plotly/Dash viewer.

``import open3d`` imports ``open3d.visualization.draw_plotly``, which imports Plotly and Dash (and
through them pandas and SciPy) although barnlab never draws with them. The build leaves that module
and those packages out; this stands in for it, so ``import open3d`` works and the Plotly viewer says why
it is missing.
"""

import sys
import types


def _missing(*_args, **_kwargs):
    raise RuntimeError("Open3D's Plotly viewer is not part of the barnlab desktop build")


_stub = types.ModuleType("open3d.visualization.draw_plotly", __doc__)
_stub.get_plotly_fig = _stub.draw_plotly = _stub.draw_plotly_server = _missing
sys.modules.setdefault(_stub.__name__, _stub)
