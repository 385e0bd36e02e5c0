"""The vehicle side: the rig (quarter car, 7-DOF four-post) and its road inputs (:mod:`.road`)."""
