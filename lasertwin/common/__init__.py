"""What every layer may use: input checks (:mod:`.validate`), atomic files (:mod:`.files`),
configurations to and from plain data (:mod:`.serial`), and worker processes that never outlive
their caller (:mod:`.processes`, :mod:`.pool`)."""
