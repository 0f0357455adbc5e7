"""The geometry layer: neighbour lists (serial, threaded, all-pairs), the spatial sort, packings,
FIRE relaxation and start states."""
