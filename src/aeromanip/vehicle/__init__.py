"""Vehicle descriptions: rotors as a list, the arm as a serial chain (TOML or URDF).

- :mod:`.spec`: the dataclasses (``VehicleSpec``, ``RotorSpec``, ``ArmSpec``, ``JointSpec``).
- :mod:`.allocation`: the 6 x n rotor allocation, its rank, layout and hover checks.
- :mod:`.build`: ``vehicle_spec(cfg)`` and the checks the configuration loader runs.
- :mod:`.urdf`: ``read_urdf(path, tip_link, pivot)``.
- :mod:`.catalog`: the shipped vehicles, ``resolve_vehicle`` and ``load_vehicle_config``.
"""
