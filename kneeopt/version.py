"""The version of kneeopt (one place; the package, the CLI and the output manifests read it)."""

__version__ = "0.1.0"
