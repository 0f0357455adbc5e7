"""The core layer: what plugins import (component base classes, the registry, the loop interface
and its pieces, the counter-based RNG, the state, block-averaged statistics). It imports nothing
else of rheosim."""
