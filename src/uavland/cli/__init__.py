"""The ``uavland`` command: one module per subcommand group, registered in ``main.COMMANDS``."""
