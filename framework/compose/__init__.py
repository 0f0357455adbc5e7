"""Compose a scene's components into one compiled chunk loop (generated source, disk-cached).

The composer writes a Python module whose ``run_chunk`` advances the state by many steps inside
Numba: neighbour-list rebuilds, the pair loop with every potential's kernel called in straight
line, the integrator's displacement (and, for a two-stage integrator, the predicted positions, a
second force pass there and the corrector), the noise draw, the boundary's fragments (box motion,
wall disks) and the observers' fragments. A component the scene lacks emits no code; each spliced
fragment is headed by a comment naming its component and slot, and a fragment that reads a name
its slot does not provide is refused when the source is generated (:mod:`.names`). The arguments
of ``run_chunk`` are declared by the components and features that need them
(:attr:`Composition.args`), and the Simulation binds them by name.

Modules: :mod:`.plan` (components, imports, declared arguments), :mod:`.forces` (pair passes),
:mod:`.noise`, :mod:`.observers`, :mod:`.boundaries`, :mod:`.gap_check`, :mod:`.sort` (spatial sorting),
:mod:`.fixed_loop`, :mod:`.substep_loop` (an adaptive integrator's, with :mod:`.path_noise`),
:mod:`.generate` (assembly), :mod:`.cache` (files, hashing, import).
"""
from rheosim.compose.cache import Composition, cache_dir, compose
from rheosim.compose.generate import build, generate_source
from rheosim.compose.errors import CompileError
from rheosim.compose.names import FragmentError
from rheosim.compose.plan import Arg

__all__ = ["Arg", "CompileError", "Composition", "FragmentError", "build", "cache_dir", "compose", "generate_source"]
