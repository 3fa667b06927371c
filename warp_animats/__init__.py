"""warp_animats: swimming animats with musculoskeletal structure, simulated in batches with NVIDIA Warp.

Importable installed (the wheel puts ``kernels/`` and ``scenes/`` inside the package as ``warp_animats.kernels``
and ``warp_animats.scenes``) and from a source checkout's root, where they sit beside ``warp_animats/``.
"""

import importlib.util as _util
import os as _os
import sys as _sys

__version__ = "0.8.0"


def _map_checkout_folders() -> None:
    """In a source checkout, registers ``kernels/`` and ``scenes/`` as this package's subpackages (pyproject's
    package-dir mapping, which an install applies and a plain ``import`` from the checkout's root does not)."""
    here = _os.path.dirname(_os.path.abspath(__file__))
    root = _os.path.dirname(here)
    for sub in ("kernels", "scenes"):
        name = f"{__name__}.{sub}"
        init = _os.path.join(root, sub, "__init__.py")
        if name in _sys.modules or _os.path.isdir(_os.path.join(here, sub)) or not _os.path.isfile(init):
            continue
        spec = _util.spec_from_file_location(name, init, submodule_search_locations=[_os.path.dirname(init)])
        module = _util.module_from_spec(spec)
        _sys.modules[name] = module
        spec.loader.exec_module(module)
        globals()[sub] = module  # as an import of the subpackage binds it on its parent


_map_checkout_folders()
