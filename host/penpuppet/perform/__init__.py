"""Performance: spatial key sets, takes, layers and their composition over time."""
