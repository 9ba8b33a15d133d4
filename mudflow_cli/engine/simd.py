"""Explicit SIMD for the pair loops: a Numba type backed by LLVM's <LANES x double>.

`F64x` is a vector of LANES doubles that lives in registers; `Mask` is the <LANES x i1> a
comparison gives. The operations are LLVM vector instructions written out by
`numba.extending.intrinsic`, so what runs is what is written: packed vaddpd / vmulpd / vdivpd /
vsqrtpd, with no fast-math flag on any of them (no reassociation, no fused multiply-add
contraction, IEEE division and square root). Each lane therefore computes exactly what the
same scalar expression computes, and a sum over lanes (`vsum`) is done in one fixed order,
((l0 + l1) + l2) + l3 ...: the same bits on any thread count and from a cached or a fresh
compile. `tests/test_simd.py` holds every operation against numpy, lane by lane, bit for bit.

Elementary functions (`vexp`, `vlog`, `vpow` and the range-limited `vexp_core`, `vpow_core`
the chord pair viscosity uses) are fdlibm's algorithms written in these operations: within 1 ulp
of the correctly rounded result (pow through log a in two parts and an exact product), four
lanes for about the price of one libm call, and, having no fast-math flag either, the same bits
everywhere. They are not libm's bits: a lane of vexp may differ from math.exp by 1 ulp.

Arithmetic operators work between two vectors and between a vector and a scalar (the scalar is
broadcast first): `a * 2.0 + b`. Comparisons give a `Mask`, which `vselect(mask, a, b)` turns
into a lane-wise choice. This is the only module of mudsph that knows about vector registers:
the engine's pair kernels use these names, nothing else does.

LANES is 4 (256-bit AVX2 registers): the width of a cluster (clusters.py) and of `vload`,
`vstore`, `vsplat`; wider clusters would fill fewer of their lanes (0.45 of the listed lanes are
inside the support at 4: benchmarks/README.md, "Vector engine, measured"). Every other operation
takes vectors of any one width, and a scalar operand is broadcast to it: `vcat(a, b)` puts two
clusters' lanes side by side (2 LANES), `vlow` / `vhigh` take them apart, so that a pass can
run its arithmetic on two clusters at once, twice the lanes per instruction. Each lane still
computes its own pair's value, so the bits are those of two LANES-wide calls
(`tests/test_simd.py`)."""

import math
import operator

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, models, overload, register_model

LANES = 4

_I32 = ir.IntType(32)


class F64x(types.Type):
    """<width x double> in a register."""

    def __init__(self, width):
        self.width = width
        super().__init__(name=f"f64x{width}")


class Mask(types.Type):
    """<width x i1>: the lanes where a comparison held."""

    def __init__(self, width):
        self.width = width
        super().__init__(name=f"mask{width}")


vec_t = F64x(LANES)
mask_t = Mask(LANES)


@register_model(F64x)
class _F64xModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, ir.VectorType(ir.DoubleType(), fe_type.width))


@register_model(Mask)
class _MaskModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, ir.VectorType(ir.IntType(1), fe_type.width))


def _vty(width=LANES):
    return ir.VectorType(ir.DoubleType(), width)


def _llvm_fn(builder, name, n_args, width=LANES):
    vty = _vty(width)
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(vty, [vty] * n_args),
                                          f"{name}.v{width}f64")


def _width_of(*tys):
    """The common width of the vector types among tys (numbers are broadcast); None if there is
    no vector, two widths differ or an operand is neither a vector nor a number."""
    if not all(isinstance(t, (F64x, Mask, types.Float, types.Integer)) for t in tys):
        return None
    widths = {t.width for t in tys if isinstance(t, (F64x, Mask))}
    return widths.pop() if len(widths) == 1 else None


def _as_vec(context, builder, value, ty, width):
    """value (a vector of `width` lanes, or a scalar, then broadcast) as an LLVM vector."""
    if isinstance(ty, F64x):
        return value
    s = context.cast(builder, value, ty, types.float64)
    v = ir.Constant(_vty(width), ir.Undefined)
    for k in range(width):
        v = builder.insert_element(v, s, ir.Constant(_I32, k))
    return v


def _pointer(context, builder, aryty, ary, index):
    arr = context.make_array(aryty)(context, builder, ary)
    ptr = cgutils.get_item_pointer(context, builder, aryty, arr, [index], wraparound=False,
                                   boundscheck=False)
    return builder.bitcast(ptr, _vty().as_pointer())


def _check_array(arr):
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.dtype == types.float64):
        raise TypeError("simd: a 1-d float64 array is needed")


# -- memory -----------------------------------------------------------------------------------

LINE = 64          # bytes of a cache line


def aligned(size, fill=0.0, dtype=np.float64):
    """An array of `size` elements set to `fill` whose data start on a cache line (LINE bytes).
    A vector of LANES doubles at a multiple of LANES then never straddles two lines: numpy
    gives 16-byte alignment, so half of the vector loads of an array starting 16 or 48 bytes
    into a line were split loads (benchmarks/README.md, "Aligned slots"). The bits do not
    change."""
    dtype = np.dtype(dtype)
    raw = np.empty(size * dtype.itemsize + LINE, np.uint8)
    skip = -raw.ctypes.data % LINE
    out = raw[skip:skip + size * dtype.itemsize].view(dtype)
    out[:] = fill
    return out


def is_aligned(a):
    """True if a's data start on a cache line."""
    return a.ctypes.data % LINE == 0


@intrinsic
def vload(typingctx, arr, i):
    """arr[i:i + LANES] as a vector (no bounds check: the caller pads its arrays)."""
    _check_array(arr)

    def codegen(context, builder, sig, args):
        return builder.load(_pointer(context, builder, sig.args[0], args[0], args[1]), align=8)
    return vec_t(arr, i), codegen


@intrinsic
def vstore(typingctx, arr, i, v):
    """arr[i:i + LANES] = v."""
    _check_array(arr)

    def codegen(context, builder, sig, args):
        builder.store(args[2], _pointer(context, builder, sig.args[0], args[0], args[1]),
                      align=8)
        return context.get_dummy_value()
    return types.none(arr, i, v), codegen


@intrinsic
def vsplat(typingctx, x):
    """(x, x, ..., x)."""
    if not isinstance(x, (types.Float, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        return _as_vec(context, builder, args[0], sig.args[0], LANES)
    return vec_t(x), codegen


# -- arithmetic -------------------------------------------------------------------------------

def _binary(instruction):
    @intrinsic
    def op(typingctx, a, b):
        w = _width_of(a, b)
        if w is None:
            return None

        def codegen(context, builder, sig, args):
            x = _as_vec(context, builder, args[0], sig.args[0], w)
            y = _as_vec(context, builder, args[1], sig.args[1], w)
            return getattr(builder, instruction)(x, y)
        return F64x(w)(a, b), codegen
    return op


vadd = _binary("fadd")
vsub = _binary("fsub")
vmul = _binary("fmul")
vdiv = _binary("fdiv")


@intrinsic
def vneg(typingctx, a):
    """-a (sign flip, as scalar negation: -0.0 for 0.0)."""
    def codegen(context, builder, sig, args):
        return builder.fneg(args[0])
    return F64x(a.width)(a), codegen


@intrinsic
def vsqrt(typingctx, a):
    """Correctly rounded square root of every lane."""
    def codegen(context, builder, sig, args):
        return builder.call(_llvm_fn(builder, "llvm.sqrt", 1, a.width), [args[0]])
    return F64x(a.width)(a), codegen


@intrinsic
def vfma(typingctx, a, b, c):
    """a b + c of every lane with one rounding (llvm.fma: IEEE fusedMultiplyAdd, the same bits
    from the CPU's FMA unit or, without one, from libm's fma). Only for the exact products of
    the elementary functions below: the pair terms never fuse (no `contract`)."""
    def codegen(context, builder, sig, args):
        return builder.call(_llvm_fn(builder, "llvm.fma", 3, a.width), list(args))
    return F64x(a.width)(a, b, c), codegen


@intrinsic
def vabs(typingctx, a):
    """|a| of every lane."""
    def codegen(context, builder, sig, args):
        return builder.call(_llvm_fn(builder, "llvm.fabs", 1, a.width), [args[0]])
    return F64x(a.width)(a), codegen


_I64 = ir.IntType(64)
_MAGIC = 0x4330000000000000        # the bits of 2^52: 2^52 + n holds the integer n in its low bits


def _ivty(width):
    return ir.VectorType(_I64, width)


def _isplat(value, width):
    return ir.Constant(_ivty(width), [ir.Constant(_I64, value)] * width)


def _dsplat(value, width):
    return ir.Constant(_vty(width), [ir.Constant(ir.DoubleType(), value)] * width)


@intrinsic
def vexp2_int(typingctx, k):
    """2^k of every lane, exactly, for lanes holding an integer k in [-1022, 1023] (any other
    lane: anything): the bits (k + 1023) << 52, built without an integer conversion (2^52 +
    k + 1023 holds k + 1023 in its low bits)."""
    w = k.width

    def codegen(context, builder, sig, args):
        biased = builder.fadd(args[0], _dsplat(float(2 ** 52 + 1023), w))
        bits = builder.shl(builder.bitcast(biased, _ivty(w)), _isplat(52, w))
        return builder.bitcast(bits, _vty(w))
    return F64x(w)(k), codegen


@intrinsic
def vexponent(typingctx, a):
    """The biased exponent field of every lane's bits, as a double (0 ... 2047; 1023 for
    [1, 2))."""
    w = a.width

    def codegen(context, builder, sig, args):
        bits = builder.lshr(builder.bitcast(args[0], _ivty(w)), _isplat(52, w))
        bits = builder.and_(bits, _isplat(0x7FF, w))
        as_double = builder.bitcast(builder.or_(bits, _isplat(_MAGIC, w)), _vty(w))
        return builder.fsub(as_double, _dsplat(float(2 ** 52), w))
    return F64x(w)(a), codegen


@intrinsic
def vmantissa(typingctx, a):
    """Every lane with its exponent field set to 1023 and its sign cleared: the m in [1, 2) of
    a = m 2^e for a normal a."""
    w = a.width

    def codegen(context, builder, sig, args):
        bits = builder.and_(builder.bitcast(args[0], _ivty(w)), _isplat(0x000FFFFFFFFFFFFF, w))
        return builder.bitcast(builder.or_(bits, _isplat(0x3FF0000000000000, w)), _vty(w))
    return F64x(w)(a), codegen


@intrinsic
def vrint(typingctx, a):
    """Every lane rounded to the nearest integer, ties to even (numpy.rint)."""
    def codegen(context, builder, sig, args):
        return builder.call(_llvm_fn(builder, "llvm.rint", 1, a.width), [args[0]])
    return F64x(a.width)(a), codegen


# -- comparisons and selection ----------------------------------------------------------------

def _compare(op):
    @intrinsic
    def cmp(typingctx, a, b):
        w = _width_of(a, b)
        if w is None:
            return None

        def codegen(context, builder, sig, args):
            return builder.fcmp_ordered(op, _as_vec(context, builder, args[0], sig.args[0], w),
                                        _as_vec(context, builder, args[1], sig.args[1], w))
        return Mask(w)(a, b), codegen
    return cmp


vlt = _compare("<")
vle = _compare("<=")
vgt = _compare(">")
vge = _compare(">=")
veq = _compare("==")
vne = _compare("!=")        # ordered: false where a lane is NaN


@intrinsic
def vselect(typingctx, m, a, b):
    """a where m holds, else b (lane by lane; the lanes not chosen may hold anything); a or b
    may be a scalar, broadcast."""
    w = _width_of(m, a, b)
    if w is None:
        return None

    def codegen(context, builder, sig, args):
        return builder.select(args[0], _as_vec(context, builder, args[1], sig.args[1], w),
                              _as_vec(context, builder, args[2], sig.args[2], w))
    return F64x(w)(m, a, b), codegen


@intrinsic
def vany(typingctx, m):
    """True when m holds in at least one lane."""
    w = m.width

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], ir.IntType(w))
        return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(w), 0))
    return types.boolean(m), codegen


# -- lanes ------------------------------------------------------------------------------------

@intrinsic
def vsum(typingctx, a):
    """((l0 + l1) + l2) + l3 ...: the lanes summed in lane order (the one fixed reduction)."""
    w = a.width

    def codegen(context, builder, sig, args):
        s = builder.extract_element(args[0], ir.Constant(_I32, 0))
        for k in range(1, w):
            s = builder.fadd(s, builder.extract_element(args[0], ir.Constant(_I32, k)))
        return s
    return types.float64(a), codegen


@intrinsic
def vlane(typingctx, a, k):
    """Lane k of a."""
    if not isinstance(k, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.extract_element(args[0], builder.trunc(args[1], _I32)
                                       if sig.args[1].bitwidth > 32 else args[1])
    return types.float64(a, k), codegen


def _shuffle(builder, a, b, lanes):
    mask = ir.Constant(ir.VectorType(_I32, len(lanes)), [ir.Constant(_I32, k) for k in lanes])
    return builder.shuffle_vector(a, b, mask)


@intrinsic
def vcat(typingctx, a, b):
    """(a, b): two vectors of one width side by side, twice as wide (a's lanes first). With
    vlow and vhigh it runs the arithmetic of two clusters at once; every lane still computes
    its own pair's value, so the bits are those of two separate calls."""
    if not (isinstance(a, F64x) and isinstance(b, F64x) and a.width == b.width):
        return None
    w = a.width

    def codegen(context, builder, sig, args):
        return _shuffle(builder, args[0], args[1], range(2 * w))
    return F64x(2 * w)(a, b), codegen


def _half(high):
    @intrinsic
    def half(typingctx, a):
        if not (isinstance(a, F64x) and a.width % 2 == 0):
            return None
        w = a.width // 2

        def codegen(context, builder, sig, args):
            return _shuffle(builder, args[0], args[0], range(w * high, w * high + w))
        return F64x(w)(a), codegen
    return half


vlow = _half(0)             # the first half of the lanes of a vcat
vhigh = _half(1)            # the second half


# -- Python operators on vectors --------------------------------------------------------------

def _is_vec(t):
    return isinstance(t, F64x)


def _is_scalar(t):
    return isinstance(t, (types.Float, types.Integer))


def _broadcasting(fn):
    def typer(a, b):
        if _is_vec(a) and _is_vec(b):
            return lambda a, b: fn(a, b)
        if (_is_scalar(a) and _is_vec(b)) or (_is_vec(a) and _is_scalar(b)):
            return lambda a, b: fn(a, b)            # the intrinsic broadcasts the scalar
        return None
    return typer


for _op, _fn in ((operator.add, vadd), (operator.sub, vsub), (operator.mul, vmul),
                 (operator.truediv, vdiv), (operator.lt, vlt), (operator.le, vle),
                 (operator.gt, vgt), (operator.ge, vge)):
    overload(_op)(_broadcasting(_fn))


@overload(operator.neg)
def _neg(a):
    if _is_vec(a):
        return lambda a: vneg(a)
    return None


@overload(max)
def _max(a, b):
    """max(a, b) lane by lane as Python's: b where b > a, else a."""
    if _is_vec(a) or _is_vec(b):
        return lambda a, b: vselect(vgt(b, a), b, a)
    return None


@overload(min)
def _min(a, b):
    """min(a, b) lane by lane as Python's: b where b < a, else a."""
    if _is_vec(a) or _is_vec(b):
        return lambda a, b: vselect(vlt(b, a), b, a)
    return None


# -- elementary functions, in lanes -----------------------------------------------------------
#
# exp and log as fdlibm computes them (Sun's e_exp.c and e_log.c: the same reductions and
# minimax coefficients), written in the vector operations above, so that four lanes cost about
# what one libm call does. Both are within 1 ulp of the correctly rounded result over their
# whole range (tests/test_simd.py measures it against numpy); they are not libm's bits.

_LN2_HI = 6.93147180369123816490e-01      # ln 2 split so that k ln2_hi is exact for |k| < 2^11
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_EXP_P1 = 1.66666666666666019037e-01
_EXP_P2 = -2.77777777770155933842e-03
_EXP_P3 = 6.61375632143793436117e-05
_EXP_P4 = -1.65339022054652515390e-06
_EXP_P5 = 4.13813679705723846039e-08
_EXP_OVER = 7.09782712893383973096e+02    # exp(x) = inf above
_EXP_UNDER = -7.45133219101941108420e+02  # exp(x) = 0 below
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_SQRT2 = 1.4142135623730951
_TWO54 = 18014398509481984.0             # 2^54: lifts a subnormal into the normal range
_TINY = 2.2250738585072014e-308          # the smallest normal double


@njit(cache=True, error_model="numpy", inline="always")
def _exp_reduced(x):
    """(k, e^r) with x = k ln 2 + r, |r| <= ln 2 / 2, for a finite x: k = rint(x / ln 2), and
    e^r = 1 + 2r / (2 - R(r)) with fdlibm's minimax R, within 1 ulp."""
    k = vrint(x * _INV_LN2)
    hi = x - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_EXP_P1 + t * (_EXP_P2 + t * (_EXP_P3 + t * (_EXP_P4 + t * _EXP_P5))))
    return k, 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)


@njit(cache=True, error_model="numpy", inline="always")
def vexp_core(x):
    """exp(x) of every lane for x in [-708.3, 709.7] (normal results; any other lane:
    anything), within 1 ulp: e^r 2^k (_exp_reduced). vexp adds the limits."""
    k, y = _exp_reduced(x)
    return y * vexp2_int(k)


@njit(cache=True, error_model="numpy", inline="always")
def vexp(x):
    """exp(x) of every lane, within 1 ulp (vexp_core), over the whole range: 2^k applied in two
    exact factors, so that results near the overflow and subnormal ones are kept; +inf above
    709.78, 0 below -745.13; a NaN lane gives NaN."""
    xc = vselect(x > _EXP_OVER, 0.0, x)                   # keep the arithmetic finite ...
    xc = vselect(xc < _EXP_UNDER, 0.0, xc)
    k, y = _exp_reduced(xc)
    ka = vrint(k * 0.5)                                   # 2^k = 2^ka 2^(k - ka): both normal
    y = (y * vexp2_int(ka)) * vexp2_int(k - ka)           # for k in [-1075, 1024]
    y = vselect(x > _EXP_OVER, math.inf, y)               # ... and place the limits after
    return vselect(x < _EXP_UNDER, 0.0, y)


@njit(cache=True, error_model="numpy", inline="always")
def _log_reduced(a, koff):
    """(k, f, s, R) with a 2^-koff = 2^k (1 + f), sqrt(2)/2 <= 1 + f < sqrt(2), s = f / (2 + f)
    and R = R(s^2) fdlibm's minimax polynomial, for a positive normal a: log(1 + f) = f - (f^2/2
    - s (f^2/2 + R))."""
    e = vexponent(a) - 1023.0 - koff
    m = vmantissa(a)
    big = m > _SQRT2
    m = vselect(big, m * 0.5, m)
    k = vselect(big, e + 1.0, e)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    return k, f, s, t2 + t1


@njit(cache=True, error_model="numpy", inline="always")
def vlog_core(a):
    """Natural logarithm of every lane for a positive normal a (any other lane: anything),
    within 1 ulp: k ln 2 + log(1 + f) (_log_reduced). vlog adds the limits."""
    k, f, s, r = _log_reduced(a, 0.0)
    hfsq = 0.5 * f * f
    return k * _LN2_HI - ((hfsq - (s * (hfsq + r) + k * _LN2_LO)) - f)


@njit(cache=True, error_model="numpy", inline="always")
def vlog(a):
    """Natural logarithm of every lane, within 1 ulp (vlog_core), over the whole range:
    subnormal lanes are scaled by 2^54 first; log(0) = -inf, log(+inf) = +inf, NaN for a < 0 or
    NaN."""
    sub = a < _TINY
    b = vselect(sub, a * _TWO54, a)
    y = vlog_core(b) - vselect(sub, 54.0 * _LN2_HI, 0.0) \
        - vselect(sub, 54.0 * _LN2_LO, 0.0)
    y = vselect(veq(a, 0.0), -math.inf, y)
    y = vselect(veq(a, math.inf), math.inf, y)
    return vselect(a >= 0.0, y, math.nan)       # a < 0 and NaN lanes


@njit(cache=True, error_model="numpy", inline="always")
def _two_product(a, b):
    """(p, e) with p = fl(a b) and p + e = a b exactly: e = fma(a, b, -p)."""
    p = a * b
    return p, vfma(a, b, -p)


@njit(cache=True, error_model="numpy", inline="always")
def _log_parts(a, koff):
    """log(a 2^-koff) = hi + lo to about 2^-60 relative, for a positive normal a: vlog_core's
    reduction and polynomial (_log_reduced), with f^2 / 2 exact (_two_product) and the large
    terms k ln 2_hi + f - f^2/2 summed with their rounding errors (two-sum); the small ones in
    plain doubles."""
    k, f, s, r = _log_reduced(a, koff)
    ff, ffe = _two_product(f, f)
    hh = 0.5 * ff                                        # f^2 / 2 = hh + 0.5 ffe, exactly
    small = s * (hh + r) - 0.5 * ffe + k * _LN2_LO
    a1 = f - hh                                          # |f| >= f^2 / 2: fast two-sum
    a1e = (f - a1) - hh
    kh = k * _LN2_HI                                     # exact: k has at most 11 bits
    b1 = kh + a1                                         # two-sum
    bb = b1 - kh
    b1e = (kh - (b1 - bb)) + (a1 - bb)
    lo = b1e + (a1e + small)
    hi = b1 + lo
    return hi, lo - (hi - b1)


@njit(cache=True, error_model="numpy", inline="always")
def _b_log_a(a, b, koff):
    """(y, dy) with y + dy = b log(a 2^-koff) to about 2^-60 relative, y = fl(y + dy): log in
    two parts (_log_parts), the product b hi exact (_two_product)."""
    hi, lo = _log_parts(a, koff)
    p, pe = _two_product(b, hi)
    pe = pe + b * lo
    y = p + pe
    return y, pe - (y - p)


@njit(cache=True, error_model="numpy", inline="always")
def vpow_core(a, b):
    """a ** b of every lane for a positive normal a (any other lane: anything), within 1 ulp for
    |b| <= 2 (2 ulp for |b| <= 40: the polynomial's rounding, times b) where a ** b lies in
    [e^-708, e^709], and clipped to that range elsewhere (about 3e-308 and
    8e307): e^(y + dy) = e^y (1 + dy), y + dy = b log a with log a in two parts (_log_parts)
    and the product exact (_two_product). vpow has the whole range and the limits."""
    y, dy = _b_log_a(a, b, 0.0)
    y = vselect(y > -708.0, y, -708.0)
    r = vexp_core(vselect(y < 709.0, y, 709.0))
    return r + r * dy


@njit(cache=True, error_model="numpy", inline="always")
def vpow(a, b):
    """a ** b of every lane, within 1 ulp for |b| <= 2 (vpow_core) over the whole range:
    subnormal a are scaled by 2^54 first, results beyond e^709.78 are inf and below e^-745.13
    zero (subnormal ones kept); 0 ** b = 0 for b > 0 and inf for b < 0, inf ** b the reverse,
    a ** 0 = 1 (also for a NaN a), NaN for a < 0 or a NaN a."""
    safe = vselect(a > 0.0, a, 1.0)               # 0, inf, NaN, a < 0: placed below
    safe = vselect(safe < math.inf, safe, 1.0)
    sub = safe < _TINY
    y, dy = _b_log_a(vselect(sub, safe * _TWO54, safe), b,
                     vselect(sub, 54.0, 0.0))
    r = vexp(y)
    r = r + r * dy
    r = vselect(y > _EXP_OVER, math.inf, r)               # the limits are vexp's (its result
    r = vselect(y < _EXP_UNDER, 0.0, r)                   # times 1 + dy keeps them finite)
    zero = veq(a, 0.0)
    r = vselect(zero, vselect(b > 0.0, 0.0, math.inf), r)
    r = vselect(veq(a, math.inf), vselect(b > 0.0, math.inf, 0.0), r)
    r = vselect(a >= 0.0, r, math.nan)
    return vselect(veq(b, 0.0), 1.0, r)
