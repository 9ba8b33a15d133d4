"""Compilation flags shared by every engine kernel.

FASTMATH allows the LLVM optimisations that do not change a result's bits between two
compilations of the same code: no NaN/inf, no signed zeros, reciprocal instead of division,
approximate functions. Reassociation ('reassoc') and fused multiply-add contraction
('contract') are left out: with them a kernel compiled fresh and the same kernel loaded from
Numba's cache were optimised differently and gave results differing by 1e-13 (numba issue
#10617), so a resumed campaign did not reproduce an uninterrupted one to the bit.
"""

FASTMATH = {"nnan", "ninf", "nsz", "arcp", "afn"}        # a set: what numba accepts
