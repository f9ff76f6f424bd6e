"""Sub-commands of the ``kneeopt`` CLI, one module per capability."""
