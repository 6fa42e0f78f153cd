"""One module per `svmix` subcommand (see svmix/cli.py)."""
