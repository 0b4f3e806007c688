"""The headless subcommands: ``ddpmi run``, ``ddpmi replay`` and ``ddpmi export``."""
