"""wallslide where users already work: python-control systems and a Gymnasium environment.

The submodules need optional dependencies and are not imported here:

- :mod:`wallslide.interop.control` (extra ``control``): the plant, any controller and the closed
  loop of a scenario as ``control.nlsys`` systems;
- :mod:`wallslide.interop.gym` (extra ``gym``): ``wallslide/WallSlide-v0``, a Gymnasium environment
  that steps the plant as digital mode does.

See ``docs/interop.md``.
"""
