/* CSV rows of doubles, each number exactly as C's and Python's "%.17g" writes it (17
 * significant digits, correctly rounded: every double round-trips), without printf's
 * multi-precision path for every normal double below 1e17 and for zeros. The 17 digits are the
 * exact product m * 5^q * 2^(q+e) of the double m * 2^e, q = 16 - floor(log10|x|), rounded half
 * to even: in 128-bit integers for 1e-11 <= |x| < 1e17 (q <= 27), in a few 64-bit limbs for the
 * tiny normal numbers DBL_MIN <= |x| < 1e-11 (q up to 325). +0 and -0 are written directly
 * ("0", "-0"). Subnormals, |x| >= 1e17, inf and nan go through snprintf.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

typedef unsigned __int128 u128;

static const uint64_t P10_16 = 10000000000000000ULL;      /* 10^16 */
static const uint64_t P10_17 = 100000000000000000ULL;     /* 10^17 */

/* 5^0 .. 5^27: the powers of 5 that fit in 64 bits */
static const uint64_t P5[28] = {
    1ULL, 5ULL, 25ULL, 125ULL, 625ULL, 3125ULL, 15625ULL, 78125ULL, 390625ULL, 1953125ULL,
    9765625ULL, 48828125ULL, 244140625ULL, 1220703125ULL, 6103515625ULL, 30517578125ULL,
    152587890625ULL, 762939453125ULL, 3814697265625ULL, 19073486328125ULL,
    95367431640625ULL, 476837158203125ULL, 2384185791015625ULL, 11920928955078125ULL,
    59604644775390625ULL, 298023223876953125ULL, 1490116119384765625ULL,
    7450580596923828125ULL};

/* |x| * 10^q for |x| = m * 2^e, 0 <= q <= 27, exactly: its floor, and rounded half to even */
static void scaled(uint64_t m, int e, int q, uint64_t *floor_out, uint64_t *round_out)
{
    u128 p = (u128)m * P5[q];               /* < 2^53 * 5^27 < 2^116 */
    int shift = q + e;
    if (shift >= 0) {                       /* an integer: callers keep it below 10^17 */
        u128 v = shift < 64 ? p << shift : (u128)P10_17 << 1;
        uint64_t w = v > (u128)P10_17 * 2 ? P10_17 * 2 : (uint64_t)v;
        *floor_out = *round_out = w;
        return;
    }
    int s = -shift;
    if (s >= 120) { *floor_out = *round_out = 0; return; }
    u128 d = p >> s;
    u128 rem = p - (d << s);
    u128 half = (u128)1 << (s - 1);
    *floor_out = (uint64_t)d;
    if (rem > half || (rem == half && (d & 1))) d += 1;
    *round_out = (uint64_t)d;
}

/* the largest q of a normal double: 16 - floor(log10(DBL_MIN)) = 324, one more for a first
 * guess of the exponent one too low */
#define WIDE_Q_MAX 325
/* m * 5^WIDE_Q_MAX < 2^53 * 2^755 fits in 13 limbs */
#define WIDE_LIMBS 14

/* The same for the tiny numbers, 27 < q <= WIDE_Q_MAX and q + e < 0: the product m * 5^q in
 * little-endian 64-bit limbs, then shifted right by s = -(q + e) bits. The callers' exponent is
 * at most one off, so the quotient is below 10^18 < 2^64. */
static void scaled_wide(uint64_t m, int e, int q, uint64_t *floor_out, uint64_t *round_out)
{
    uint64_t limb[WIDE_LIMBS] = {m};
    int n = 1;
    for (int left = q; left > 0; ) {
        int k = left < 27 ? left : 27;
        left -= k;
        u128 carry = 0;
        for (int i = 0; i < n; i++) {
            u128 t = (u128)limb[i] * P5[k] + carry;
            limb[i] = (uint64_t)t;
            carry = t >> 64;
        }
        if (carry) limb[n++] = (uint64_t)carry;
    }
    int s = -(q + e);
    int w = s >> 6, b = s & 63;             /* the quotient's lowest bit: bit b of limb w */
    uint64_t lo = w < n ? limb[w] : 0, hi = w + 1 < n ? limb[w + 1] : 0;
    uint64_t d = b ? (lo >> b) | (hi << (64 - b)) : lo;
    int h = s - 1;                          /* the half bit; the product has more than s bits */
    int hw = h >> 6, hb = h & 63;
    int half = (int)((limb[hw] >> hb) & 1);
    uint64_t below = limb[hw] & ((1ULL << hb) - 1);
    for (int i = 0; i < hw; i++) below |= limb[i];
    *floor_out = d;
    if (half && (below || (d & 1))) d += 1;
    *round_out = d;
}

static int slow(double x, char *out)
{
    if (isnan(x)) { memcpy(out, "nan", 3); return 3; }
    return snprintf(out, 32, "%.17g", x);
}

static const char DIGIT_PAIRS[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* One number; returns its length (at most 24 characters). */
static int format17(double x, char *out)
{
    double ax = fabs(x);
    if (ax == 0) {
        if (signbit(x)) { memcpy(out, "-0", 2); return 2; }
        *out = '0';
        return 1;
    }
    if (!(ax >= DBL_MIN && ax < 1e17)) return slow(x, out);
    uint64_t bits;
    memcpy(&bits, &ax, sizeof bits);
    int biased = (int)(bits >> 52);                  /* normal here */
    uint64_t m = (bits & ((1ULL << 52) - 1)) | (1ULL << 52);
    int e = biased - 1075;                           /* ax = m * 2^e */
    /* floor(log10(ax)) is floor((e2 - 1) log10 2) or one more, ax in [2^(e2-1), 2^e2) */
    int t = (biased - 1023) * 78913;                 /* 78913 / 2^18 ~ log10(2) */
    int X = t >= 0 ? t >> 18 : -((-t + (1 << 18) - 1) >> 18);
    uint64_t fl = 0, d = 0;
    for (int tries = 0; ; tries++) {        /* X = floor(log10(|x|)), exactly */
        int q = 16 - X;
        if (tries == 3 || q < 0 || q > WIDE_Q_MAX) return slow(x, out);
        if (q <= 27) scaled(m, e, q, &fl, &d);
        else scaled_wide(m, e, q, &fl, &d);
        if (fl >= P10_17) X += 1;
        else if (fl < P10_16) X -= 1;
        else break;
    }
    if (d == P10_17) { d = P10_16; X += 1; }   /* rounding carried into a new digit */
    char dig[18];
    dig[0] = (char)('0' + d / P10_16);
    d %= P10_16;
    for (int i = 16; i > 0; i -= 2) {
        memcpy(dig + i - 1, DIGIT_PAIRS + 2 * (d % 100), 2);
        d /= 100;
    }
    int nd = 17;
    while (nd > 1 && dig[nd - 1] == '0') nd--;     /* %g drops trailing zeros */
    char *o = out;
    if (x < 0) *o++ = '-';
    if (X < -4 || X >= 17) {
        *o++ = dig[0];
        if (nd > 1) { *o++ = '.'; memcpy(o, dig + 1, nd - 1); o += nd - 1; }
        *o++ = 'e';
        int ex = X;
        if (ex < 0) { *o++ = '-'; ex = -ex; } else *o++ = '+';
        if (ex < 10) *o++ = '0';
        if (ex >= 100) { *o++ = (char)('0' + ex / 100); ex %= 100; *o++ = (char)('0' + ex / 10); }
        else if (ex >= 10) *o++ = (char)('0' + ex / 10);
        *o++ = (char)('0' + ex % 10);
    } else if (X >= 0) {
        memcpy(o, dig, X + 1); o += X + 1;
        if (nd > X + 1) { *o++ = '.'; memcpy(o, dig + X + 1, nd - X - 1); o += nd - X - 1; }
    } else {
        *o++ = '0'; *o++ = '.';
        for (int i = 0; i < -X - 1; i++) *o++ = '0';
        memcpy(o, dig, nd); o += nd;
    }
    return (int)(o - out);
}

/* Rows "t,v1,...,vn\n" for times[r], rows[r*ncols ...] into out; the bytes written.
 * out must hold nrows * (ncols + 1) * 25 bytes. */
EXPORT int64_t csv_rows(const double *times, const double *rows, int64_t nrows, int64_t ncols,
                        char *out)
{
    char *o = out;
    for (int64_t r = 0; r < nrows; r++) {
        o += format17(times[r], o);
        const double *row = rows + r * ncols;
        for (int64_t j = 0; j < ncols; j++) {
            *o++ = ',';
            o += format17(row[j], o);
        }
        *o++ = '\n';
    }
    return (int64_t)(o - out);
}

/* The same for single numbers (tests). */
EXPORT int format_double(double x, char *out)
{
    int n = format17(x, out);
    out[n] = 0;
    return n;
}
