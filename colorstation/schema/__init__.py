"""What a scene file may hold: the known keys of every table (:mod:`.keys`) and the
physical and size limits of its values (:mod:`.limits`)."""
