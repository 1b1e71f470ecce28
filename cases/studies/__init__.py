"""One module per gkflight subcommand."""
