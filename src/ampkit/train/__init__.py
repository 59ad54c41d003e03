"""Training: configs, the trainer loop, checkpoints, logging and the CLI commands."""
