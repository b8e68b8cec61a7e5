"""The screens of the operator TUI."""
