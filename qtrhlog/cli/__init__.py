"""Command-line interface (typer). Only this package imports typer."""
