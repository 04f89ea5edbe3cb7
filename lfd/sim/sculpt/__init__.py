"""The 2-DOF admittance-controlled sculpting device of paper 000, in plasticine (no PyBullet).

* :mod:`lfd.sim.sculpt.device` -- the device and the media it engraves (:class:`SculptWorld`);
* :mod:`lfd.sim.sculpt.params` -- its parameters as plain dataclasses (the config schemas of
  ``sim``, ``sim/medium``, ``task.demonstrator`` and ``task.sensors`` are built from them);
* :mod:`lfd.sim.sculpt.teacher` -- the human demonstrator and the device's sensors, which record
  the demonstrations.

Apart from the PyBullet worlds of paper 001 (``lfd/sim/*.py``): importing this package loads nothing.
"""
