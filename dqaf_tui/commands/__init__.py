"""One module per subcommand: each turns arguments into core calls and prints results."""
