# SPDX-License-Identifier: Apache-2.0
"""Figures, kept apart from computation. Each module draws one kind of picture."""
