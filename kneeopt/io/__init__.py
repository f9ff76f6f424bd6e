"""Result files: atomic writing, motion and result formats."""
