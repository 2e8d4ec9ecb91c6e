"""The fuzz suite (issue 14): generated hostile inputs through the real CLI; see ``__main__`` for --long."""
