"""One module and one console script per node; each only translates messages and parameters."""
