"""Backends: where the vehicle lives. Each implements ``uavland.backends.base.Backend``."""
