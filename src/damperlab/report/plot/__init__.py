"""Figures, kept apart from computation. Each module draws one kind of picture."""
