"""What the benchmarks share and are not themselves: data writers and the browser launcher."""
