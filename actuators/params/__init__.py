"""Parameter files of the actuator models (package data): ``<model>_<set>.toml``, SI units."""
