"""The smoothers, one per file: plain Laplace, smart Laplace, and the paper's constrained Laplace."""
