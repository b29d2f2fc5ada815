"""Sub-commands of the ``fode`` CLI: each module has HELP, add_arguments(parser), run(args)."""
