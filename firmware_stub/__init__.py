"""Controller side of pil-bench, written the way autopilot firmware is.

Everything here talks MAVLink only and knows nothing of the host simulator: it never imports
``pil_bench``. State is allocated once; ``update`` methods use scalar float arithmetic with
explicit Euler steps at the control period, so each block can be ported to C line by line.
"""

__version__ = "0.1.0"

# The modules the build compiles (setup.py): their names, for what a run records of itself.
KERNELS = ("scalar", "differentiators", "observers")


def compiled() -> list[str]:
    """The kernels this process imported as compiled extensions (setup.py); the rest, if any,
    run as the Python beside them."""
    import importlib
    import importlib.machinery

    native = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    return [name for name in KERNELS
            if (importlib.import_module(f"{__name__}.{name}").__file__ or "").endswith(native)]
