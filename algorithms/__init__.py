"""Built-in adapters: one module per algorithm, each with its parameters and named variants."""
