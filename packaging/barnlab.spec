# PyInstaller spec: one-folder build of barnlab for Linux x86-64 (run via packaging/build.sh).
#
# What static analysis cannot see, and is therefore named here:
# - the CLI imports its command modules by name (app.cli.COMMAND_MODULES);
# - pyvista imports its VTK modules lazily from tables in pyvista._vtk (the 3D preview uses pyvistaqt);
# - Open3D's rendering resources (fonts, materials) are data files;
# - pyrealsense2 is imported only when a RealSense recording is read (where it is installed).
# Qt platform plugins (xcb, wayland, offscreen, ...), cv2, onnxruntime's provider libraries and
# pycocotools' extension come from PyInstaller's own hooks.
import importlib.util
import sys
from pathlib import Path

from PyInstaller.utils.hooks import collect_data_files, collect_submodules, copy_metadata

root = Path(SPECPATH).parent
sys.path.insert(0, str(root))
from app.cli import COMMAND_MODULES  # noqa: E402


def vtk_modules() -> list[str]:
    """The VTK modules pyvista may import lazily; all of VTK when its tables are not found."""
    try:
        from pyvista import _vtk
        names = set(_vtk._CORE_MODULES) | set(_vtk._PLOTTING_MODULES) | set(_vtk._OPENGL_MODULES)
        names |= set(_vtk._VTK_CLASS_TO_MODULE.values())
    except (ImportError, AttributeError):
        return ["vtkmodules.all"]
    # Imported for their side effects (render factories, text, 2D context) or by special loaders.
    names |= {"vtkRenderingContextOpenGL2", "vtkRenderingMatplotlib", "vtkPythonContext2D"}
    return sorted(f"vtkmodules.{name}" for name in names)


hidden = ([f"app.commands.{name}" for name in COMMAND_MODULES]
          + collect_submodules("app") + collect_submodules("labeling") + collect_submodules("reconstruction")
          + collect_submodules("pyvistaqt") + ["vtkmodules.qt", "vtkmodules.util.data_model"] + vtk_modules()
          + (["pyrealsense2"] if importlib.util.find_spec("pyrealsense2") else []))
datas = ([(str(root / "assets" / name), "assets") for name in ("barnlab.png", "barnlab.svg")]
         + collect_data_files("open3d", subdir="resources") + copy_metadata("barnlab"))
# Never used by barnlab: Open3D-ML (TensorFlow/PyTorch ops), Open3D's Plotly viewer (rthook_open3d.py
# stands in for it) with Plotly, Dash, pandas and SciPy behind it, all of VTK (pyvista's type-checking
# import of `vtk`), notebooks, test tools, and Ray (the cluster extra of a development install).
excludes = ["open3d.ml.tf", "open3d.ml.torch", "open3d._ml3d", "open3d.visualization.tensorboard_plugin",
            "open3d.visualization.draw_plotly", "plotly", "dash", "pandas", "scipy", "vtk", "vtkmodules.all",
            "torch", "tensorflow", "tkinter", "IPython", "ipywidgets", "jupyter_core", "notebook", "trame",
            "trame_vtk", "pytest", "_pytest", "hypothesis", "evo", "ray"]

a = Analysis([str(root / "packaging" / "entry.py")], pathex=[str(root)], datas=datas, hiddenimports=hidden,
             excludes=excludes, runtime_hooks=[str(root / "packaging" / "rthook_open3d.py")], noarchive=False)
pyz = PYZ(a.pure)
exe = EXE(pyz, a.scripts, [], exclude_binaries=True, name="barnlab", console=True)
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="barnlab")
