"""Reading and writing files: measured runs (:mod:`.measured`)."""
