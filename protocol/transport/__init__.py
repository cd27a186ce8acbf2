"""The Zenoh side of the protocol: sessions, the bus shell every node drives its core with,
credentials and access control, and what a joining process fetches from the world. The
pure floor (`protocol` beside this package) imports none of it."""
