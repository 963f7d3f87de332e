/* CSV rows of doubles, each number exactly as C's and Python's "%.17g" writes it (17
 * significant digits, correctly rounded: every double round-trips), without printf for every
 * normal double below 1e17 and for zeros.
 *
 * A normal |x| = m * 2^e (2^52 <= m < 2^53) has the decimal exponent X = floor(log10|x|),
 * found exactly from e and one comparison with a table of powers of ten. Its 17 digits are the
 * integer |x| * 10^q, q = 16 - X, rounded half to even, from the exact product
 * m * 5^q * 2^(q+e): with 5^q in 64 bits for 1e-11 <= |x| < 1e17 (q <= 27), in 128 bits for
 * 1e-38 <= |x| < 1e-11 (q <= 54), in a few 64-bit limbs for DBL_MIN <= |x| < 1e-38 (q up to
 * 324). The digits become characters eight at a time, one in each byte of a 64-bit word, and
 * are laid out as %g does (fixed point for -4 <= X < 17, else d.ddde-XX; trailing zeros
 * dropped) by stores of fixed sizes: a number writes at most 24 bytes from where it starts,
 * some of them past its end, which the next number or separator overwrites. +0 and -0 are
 * written directly ("0", "-0"); subnormals, |x| >= 1e17, inf and nan go through snprintf.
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

/* POW10_CEIL[k - POW10_CEIL_FIRST] for k = -307 .. 17: the smallest double >= 10^k (10^k itself
 * for k >= 0), in hexadecimal so that no decimal-to-binary rounding intervenes (computed with
 * exact rationals). A double is >= 10^k if and only if it is >= this entry: no double lies
 * between 10^k and the entry. */
#define POW10_CEIL_FIRST (-307)
static const double POW10_CEIL[17 - POW10_CEIL_FIRST + 1] = {
    0x1.1fa182c40c60ep-1020, 0x1.6789e3750f791p-1017, 0x1.c16c5c5253576p-1014,
    0x1.18e3b9b37416ap-1010, 0x1.5f1ca820511c4p-1007, 0x1.b6e3d22865635p-1004,
    0x1.124e63593f5e1p-1000, 0x1.56e1fc2f8f359p-997, 0x1.ac9a7b3b7303p-994, 0x1.0be08d0527e1ep-990,
    0x1.4ed8b04671da5p-987, 0x1.a28edc580e50ep-984, 0x1.059949b708f29p-980, 0x1.46ff9c24cb2f3p-977,
    0x1.98bf832dfdfbp-974, 0x1.feef63f97d79cp-971, 0x1.3f559e7bee6c2p-967, 0x1.8f2b061aea072p-964,
    0x1.f2f5c7a1a488ep-961, 0x1.37d99cc506d59p-957, 0x1.85d003f6488afp-954, 0x1.e74404f3daadbp-951,
    0x1.308a831868ac9p-947, 0x1.7cad23de82d7bp-944, 0x1.dbd86cd6238dap-941, 0x1.29674405d6388p-937,
    0x1.73c115074bc6ap-934, 0x1.d0b15a491eb85p-931, 0x1.226ed86db3333p-927, 0x1.6b0a8e892p-924,
    0x1.c5cd322b68p-921, 0x1.1ba03f5b21p-917, 0x1.62884f31e94p-914, 0x1.bb2a62fe639p-911,
    0x1.14fa7ddefe3ap-907, 0x1.5a391d56bdc88p-904, 0x1.b0c764ac6d3aap-901, 0x1.0e7c9eebc444ap-897,
    0x1.521bc6a6b555dp-894, 0x1.a6a2b85062ab4p-891, 0x1.0825b3323dab1p-887, 0x1.4a2f1ffecd15dp-884,
    0x1.9cbae7fe805b4p-881, 0x1.01f4d0ff1039p-877, 0x1.4272053ed4474p-874, 0x1.930e868e89591p-871,
    0x1.f7d228322baf6p-868, 0x1.3ae3591f5b4dap-864, 0x1.899c2f673221p-861, 0x1.ec033b40fea94p-858,
    0x1.338205089f29dp-854, 0x1.8062864ac6f44p-851, 0x1.e07b27dd78b14p-848, 0x1.2c4cf8ea6b6edp-844,
    0x1.77603725064a8p-841, 0x1.d53844ee47dd2p-838, 0x1.25432b14ecea3p-834, 0x1.6e93f5da2824cp-831,
    0x1.ca38f350b22dfp-828, 0x1.1e6398126f5ccp-824, 0x1.65fc7e170b33ep-821, 0x1.bf7b9d9cce00ep-818,
    0x1.17ad428200c09p-814, 0x1.5d98932280f0bp-811, 0x1.b4feb7eb212cep-808, 0x1.111f32f2f4bc1p-804,
    0x1.5566ffafb1eb1p-801, 0x1.aac0bf9b9e65dp-798, 0x1.0ab877c142ffap-794, 0x1.4d6695b193bf9p-791,
    0x1.a0c03b1df8af7p-788, 0x1.047824f2bb6dap-784, 0x1.45962e2f6a491p-781, 0x1.96fbb9bb44db5p-778,
    0x1.fcbaa82a16122p-775, 0x1.3df4a91a4dcb5p-771, 0x1.8d71d360e13e3p-768, 0x1.f0ce4839198dbp-765,
    0x1.3680ed23aff89p-761, 0x1.8421286c9bf6bp-758, 0x1.e5297287c2f46p-755, 0x1.2f39e794d9d8cp-751,
    0x1.7b08617a104efp-748, 0x1.d9ca79d89462ap-745, 0x1.281e8c275cbdbp-741, 0x1.72262f3133ed1p-738,
    0x1.ceafbafd80e85p-735, 0x1.212dd4de70914p-731, 0x1.69794a160cb58p-728, 0x1.c3d79c9b8fe2ep-725,
    0x1.1a66c1e139eddp-721, 0x1.6100725988694p-718, 0x1.b9408eefea839p-715, 0x1.13c85955f2924p-711,
    0x1.58ba6fab6f36dp-708, 0x1.aee90b964b048p-705, 0x1.0d51a73deee2dp-701, 0x1.50a6110d6a9b8p-698,
    0x1.a4cf9550c5426p-695, 0x1.0701bd527b498p-691, 0x1.48c22ca71a1bep-688, 0x1.9af2b7d0e0a2dp-685,
    0x1.00d7b2e28c65cp-681, 0x1.410d9f9b2f7f3p-678, 0x1.91510781fb5fp-675, 0x1.f5a549627a36cp-672,
    0x1.39874ddd8c624p-668, 0x1.87e92154ef7adp-665, 0x1.e9e369aa2b598p-662, 0x1.322e220a5b17fp-658,
    0x1.7eb9aa8cf1ddfp-655, 0x1.de6815302e556p-652, 0x1.2b010d3e1cf56p-648, 0x1.75c1508da432bp-645,
    0x1.d331a4b10d3f6p-642, 0x1.23ff06eea847ap-638, 0x1.6cfec8aa52598p-635, 0x1.c83e7ad4e6efep-632,
    0x1.1d270cc51055fp-628, 0x1.6470cff6546b7p-625, 0x1.bd8d03f3e9864p-622, 0x1.1678227871f3fp-618,
    0x1.5c162b168e70fp-615, 0x1.b31bb5dc320d2p-612, 0x1.0ff151a99f483p-608, 0x1.53eda614071a4p-605,
    0x1.a8e90f9908e0dp-602, 0x1.0991a9bfa58c8p-598, 0x1.4bf6142f8eefap-595, 0x1.9ef3993b72ab9p-592,
    0x1.03583fc527ab4p-588, 0x1.442e4fb671961p-585, 0x1.9539e3a40dfb9p-582, 0x1.fa885c8d117a7p-579,
    0x1.3c9539d82aec8p-575, 0x1.8bba884e35a7ap-572, 0x1.eea92a61c3119p-569, 0x1.3529ba7d19ebp-565,
    0x1.8274291c6065bp-562, 0x1.e3113363787f2p-559, 0x1.2deac01e2b4f7p-555, 0x1.79657025b6235p-552,
    0x1.d7becc2f23ac2p-549, 0x1.26d73f9d764bap-545, 0x1.708d0f84d3de8p-542, 0x1.ccb0536608d62p-539,
    0x1.1fee341fc585dp-535, 0x1.67e9c127b6e75p-532, 0x1.c1e43171a4a12p-529, 0x1.192e9ee706e4bp-525,
    0x1.5f7a46a0c89dep-522, 0x1.b758d848fac55p-519, 0x1.1297872d9cbb5p-515, 0x1.573d68f903ea3p-512,
    0x1.ad0cc33744e4bp-509, 0x1.0c27fa028b0efp-505, 0x1.4f31f8832dd2bp-502, 0x1.a2fe76a3f9475p-499,
    0x1.05df0a267bccap-495, 0x1.4756ccb01abfcp-492, 0x1.992c7fdc216fbp-489, 0x1.ff779fd329cb9p-486,
    0x1.3faac3e3fa1f4p-482, 0x1.8f9574dcf8a71p-479, 0x1.f37ad21436d0dp-476, 0x1.382cc34ca2428p-472,
    0x1.8637f41fcad32p-469, 0x1.e7c5f127bd87fp-466, 0x1.30dbb6b8d674fp-462, 0x1.7d12a4670c123p-459,
    0x1.dc574d80cf16cp-456, 0x1.29b69070816e3p-452, 0x1.7424348ca1c9cp-449, 0x1.d12d41afca3c3p-446,
    0x1.22bc490dde65ap-442, 0x1.6b6b5b5155ff1p-439, 0x1.c6463225ab7edp-436, 0x1.1bebdf578b2f4p-432,
    0x1.62e6d72d6dfb1p-429, 0x1.bba08cf8c979dp-426, 0x1.1544581b7dec2p-422, 0x1.5a956e225d673p-419,
    0x1.b13ac9aaf4c0fp-416, 0x1.0ec4be0ad8f8ap-412, 0x1.5275ed8d8f36cp-409, 0x1.a71368f0f3047p-406,
    0x1.086c219697e2dp-402, 0x1.4a8729fc3ddb8p-399, 0x1.9d28f47b4d525p-396, 0x1.023998cd10538p-392,
    0x1.42c7ff0054685p-389, 0x1.9379fec069827p-386, 0x1.f8587e7083e3p-383, 0x1.3b374f06526dep-379,
    0x1.8a0522c7e7096p-376, 0x1.ec866b79e0cbbp-373, 0x1.33d4032c2c7f5p-369, 0x1.80c903f7379f2p-366,
    0x1.e0fb44f50586fp-363, 0x1.2c9d0b1923745p-359, 0x1.77c44ddf6c516p-356, 0x1.d5b561574765cp-353,
    0x1.25915cd68c9fap-349, 0x1.6ef5b40c2fc78p-346, 0x1.cab3210f3bb96p-343, 0x1.1eaff4a98553ep-339,
    0x1.665bf1d3e6a8dp-336, 0x1.bff2ee48e053p-333, 0x1.17f7d4ed8c33ep-329, 0x1.5df5ca28ef40ep-326,
    0x1.b5733cb32b111p-323, 0x1.116805effaeabp-319, 0x1.55c2076bf9a56p-316, 0x1.ab328946f80ebp-313,
    0x1.0aff95cc5b093p-309, 0x1.4dbf7b3f71cb8p-306, 0x1.a12f5a0f4e3e5p-303, 0x1.04bd984990e7p-299,
    0x1.45ecfe5bf520bp-296, 0x1.97683df2f268ep-293, 0x1.fd424d6faf031p-290, 0x1.3e497065cd61fp-286,
    0x1.8ddbcc7f40ba7p-283, 0x1.f152bf9f10e9p-280, 0x1.36d3b7c36a91ap-276, 0x1.8488a5b445361p-273,
    0x1.e5aacf2156839p-270, 0x1.2f8ac174d6124p-266, 0x1.7b6d71d20b96dp-263, 0x1.da48ce468e7c8p-260,
    0x1.286d80ec190ddp-256, 0x1.7288e1271f514p-253, 0x1.cf2b1970e7259p-250, 0x1.217aefe690778p-246,
    0x1.69d9abe034956p-243, 0x1.c45016d841babp-240, 0x1.1ab20e472914bp-236, 0x1.615e91d8f359ep-233,
    0x1.b9b6364f30305p-230, 0x1.1411e1f17e1e3p-226, 0x1.59165a6ddda5cp-223, 0x1.af5bf109550f3p-220,
    0x1.0d9976a5d5298p-216, 0x1.50ffd44f4a73ep-213, 0x1.a53fc9631d10dp-210, 0x1.0747ddddf22a8p-206,
    0x1.4919d5556eb52p-203, 0x1.9b604aaaca627p-200, 0x1.011c2eaabe7d8p-196, 0x1.41633a556e1cep-193,
    0x1.91bc08eac9a42p-190, 0x1.f62b0b257c0d2p-187, 0x1.39dae6f76d884p-183, 0x1.8851a0b548ea4p-180,
    0x1.ea6608e29b24dp-177, 0x1.327fc58da0f7p-173, 0x1.7f1fb6f10934cp-170, 0x1.dee7a4ad4b81fp-167,
    0x1.2b50c6ec4f314p-163, 0x1.7624f8a762fd9p-160, 0x1.d3ae36d13bbcfp-157, 0x1.244ce242c5561p-153,
    0x1.6d601ad376abap-150, 0x1.c8b8218854568p-147, 0x1.1d7314f534b61p-143, 0x1.64cfda3281e39p-140,
    0x1.be03d0bf225c7p-137, 0x1.16c262777579dp-133, 0x1.5c72fb1552d84p-130, 0x1.b38fb9daa78e5p-127,
    0x1.1039d428a8b8fp-123, 0x1.54484932d2e73p-120, 0x1.a95a5b7f87a0fp-117, 0x1.09d8792fb4c4ap-113,
    0x1.4c4e977ba1f5cp-110, 0x1.9f623d5a8a733p-107, 0x1.039d66589688p-103, 0x1.4484bfeebc2ap-100,
    0x1.95a5efea6b348p-97, 0x1.fb0f6be50601ap-94, 0x1.3ce9a36f23c1p-90, 0x1.8c240c4aecb14p-87,
    0x1.ef2d0f5da7dd9p-84, 0x1.357c299a88ea8p-80, 0x1.82db34012b252p-77, 0x1.e392010175ee6p-74,
    0x1.2e3b40a0e9b5p-70, 0x1.79ca10c924224p-67, 0x1.d83c94fb6d2adp-64, 0x1.2725dd1d243acp-60,
    0x1.70ef54646d497p-57, 0x1.cd2b297d889bdp-54, 0x1.203af9ee75616p-50, 0x1.6849b86a12b9cp-47,
    0x1.c25c268497682p-44, 0x1.19799812dea12p-40, 0x1.5fd7fe1796496p-37, 0x1.b7cdfd9d7bdbbp-34,
    0x1.12e0be826d695p-30, 0x1.5798ee2308c3ap-27, 0x1.ad7f29abcaf49p-24, 0x1.0c6f7a0b5ed8ep-20,
    0x1.4f8b588e368f1p-17, 0x1.a36e2eb1c432dp-14, 0x1.0624dd2f1a9fcp-10, 0x1.47ae147ae147bp-7,
    0x1.999999999999ap-4, 0x1p+0, 0x1.4p+3, 0x1.9p+6, 0x1.f4p+9, 0x1.388p+13, 0x1.86ap+16,
    0x1.e848p+19, 0x1.312dp+23, 0x1.7d784p+26, 0x1.dcd65p+29, 0x1.2a05f2p+33, 0x1.74876e8p+36,
    0x1.d1a94a2p+39, 0x1.2309ce54p+43, 0x1.6bcc41e9p+46, 0x1.c6bf52634p+49, 0x1.1c37937e08p+53,
    0x1.6345785d8ap+56,
};

/* floor(log10(ax)) for a normal ax < 1e17 in [2^E, 2^(E+1)): log10(ax) lies in
 * [E log10(2), (E + 1) log10(2)), an interval shorter than 1, so the floor is floor(E log10(2))
 * or one more, and the table says which. floor(E * 78913 / 2^18) = floor(E log10(2)) for every
 * E of a normal double, -1022 <= E <= 1023 (checked exhaustively with exact arithmetic). */
static int decimal_exponent(double ax, int E)
{
    int low = ((E * 78913 + (308 << 18)) >> 18) - 308;   /* shifts a positive number */
    return low + (ax >= POW10_CEIL[low + 1 - POW10_CEIL_FIRST]);
}

/* (hi 2^64 + lo + f) / 2^t rounded half to even, 0 < t < 64, for a fraction 0 <= f < 1 that
 * is zero unless `inexact`: adding half of 2^t to lo rounds half up; a tie (the bits below the
 * quotient exactly one half) then goes back down when it went to odd. */
static uint64_t shifted_rounded(uint64_t hi, uint64_t lo, int inexact, int t)
{
    uint64_t half = 1ULL << (t - 1);
    lo += half;
    hi += lo < half;
    uint64_t d = hi << (64 - t) | lo >> t;
    uint64_t tie = (lo << (64 - t)) == 0 && !inexact;
    return d - (tie & d);
}

/* |x| * 10^q rounded half to even, for |x| = m * 2^e and 0 <= q <= 27 with the result in
 * [10^16, 10^17]: the value is m * 5^q * 2^(q+e) exactly. 5^q shifted left by z = clz(5^q) has
 * its top bit at bit 63, so the product p = m * 5^q * 2^z lies in [2^115, 2^117) and the value
 * is p / 2^s, s = z - q - e; the value, within [10^16, 10^17), so within [2^53, 2^57), gives
 * 58 < s < 64. */
static uint64_t scaled(uint64_t m, int e, int q)
{
    int z = __builtin_clzll(P5[q]);
    u128 p = (u128)m * (P5[q] << z);
    return shifted_rounded((uint64_t)(p >> 64), (uint64_t)p, 0, z - q - e);
}

/* The same for 27 < q <= 54 (1e-38 <= |x| < 1e-11): 5^q = 5^27 5^(q-27) < 2^126 in 128 bits,
 * shifted left by z (2 <= z <= 62 bits) to its top bit at bit 127; the product with m lies in
 * [2^179, 2^181), three limbs, and the value is the product / 2^s, 122 < s = z - q - e < 128:
 * the top two limbs / 2^(s-64), the lowest limb below the point. */
static uint64_t scaled_128(uint64_t m, int e, int q)
{
    u128 f = (u128)P5[27] * P5[q - 27];
    uint64_t fh = (uint64_t)(f >> 64), fl = (uint64_t)f;
    int z = __builtin_clzll(fh);
    fh = fh << z | fl >> (64 - z);
    fl <<= z;
    u128 low = (u128)m * fl, high = (u128)m * fh;
    u128 middle = (low >> 64) + (uint64_t)high;
    uint64_t top = (uint64_t)(high >> 64) + (uint64_t)(middle >> 64);
    return shifted_rounded(top, (uint64_t)middle, (uint64_t)low != 0, z - q - e - 64);
}

/* m * 5^324 < 2^53 * 2^753: 13 limbs of 64 bits */
#define WIDE_LIMBS 13

/* The same for the tiniest numbers, 54 < q <= 324 (DBL_MIN <= |x| < 1e-38): the product
 * m * 5^q in little-endian 64-bit limbs, then shifted right by s = -(q + e) bits; the quotient
 * is below 10^17 < 2^64. Not inlined: the limbs would cost every number a larger frame. */
__attribute__((noinline)) static uint64_t scaled_wide(uint64_t m, int e, int q)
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
    if (half && (below || (d & 1))) d += 1;
    return d;
}

static int slow(double x, char *out)
{
    if (isnan(x)) { memcpy(out, "nan", 3); return 3; }
    return snprintf(out, 32, "%.17g", x);
}

/* Words of characters are built with the first character in the lowest byte: the order of
 * memory on a little-endian machine, reversed on a big-endian one. */
static void store64(char *o, uint64_t w)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    w = __builtin_bswap64(w);
#endif
    memcpy(o, &w, 8);
}

static uint64_t load64(const unsigned char *p)
{
    uint64_t w;
    memcpy(&w, p, 8);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    w = __builtin_bswap64(w);
#endif
    return w;
}

/* The eight decimal digits of n < 10^8 (leading zeros kept), the first in the lowest byte, as
 * values 0..9. n is split into two numbers of 4 digits in the two 32-bit halves of a word, each
 * of them into two of 2 digits in 16-bit lanes, each of those into two digits in bytes. A split
 * of the lanes v into quotients h and remainders v - k h, the remainders in the upper half of
 * each lane, is (v << bits) + h (1 - k 2^bits); the quotients are multiplications of the whole
 * word: x * 10486 >> 20 = x / 100 for x < 10^4 and x * 103 >> 10 = x / 10 for x < 100 (rounded
 * down). No product leaves its lane, and the masks remove what the shifts bring down from the
 * lane above. */
static inline uint64_t digit_bytes(uint32_t n)
{
    uint64_t v = ((uint64_t)n << 32) + (uint64_t)(n / 10000) * (1 - (10000ULL << 32));
    uint64_t hundreds = (v * 10486 >> 20) & 0x0000007F0000007FULL;
    v = (v << 16) + hundreds * (1 - (100ULL << 16));
    uint64_t tens = (v * 103 >> 10) & 0x000F000F000F000FULL;
    return (v << 8) + tens * (1 - (10ULL << 8));
}

static const uint64_t ASCII_ZEROS = 0x3030303030303030ULL;   /* '0' in every byte */
static const uint64_t POINTS = 0x2E2E2E2E2E2E2E2EULL;        /* '.' in every byte */

/* 24 bytes of 0xFF, then 24 zero bytes: bytes_below(n) is a window of eight of them */
static const unsigned char ONES_THEN_ZEROS[48] = {
    255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255,
    255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255};

/* A mask of the bytes 0 .. n-1 of a word (none for n <= 0, all for n >= 8), -16 <= n <= 24 */
static uint64_t bytes_below(int n)
{
    return load64(ONES_THEN_ZEROS + 24 - n);
}

/* Eight characters of a number with a point: those of `digits` before byte `at`, a point at
 * `at`, those of `shifted` (the digits one byte later) after it; `at` may be outside 0..7. */
static uint64_t with_point(uint64_t digits, uint64_t shifted, int at)
{
    uint64_t before = bytes_below(at), through = bytes_below(at + 1);
    return (digits & before) | (POINTS & through & ~before) | (shifted & ~through);
}

static const char DIGIT_PAIRS[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* "e-XX" or "e-XXX" for 5 <= ex <= 308; its length */
static int negative_exponent(char *o, int ex)
{
    o[0] = 'e';
    o[1] = '-';
    if (ex < 100) { memcpy(o + 2, DIGIT_PAIRS + 2 * ex, 2); return 4; }
    o[2] = (char)('0' + ex / 100);
    memcpy(o + 3, DIGIT_PAIRS + 2 * (ex % 100), 2);
    return 5;
}

/* A normal number below 1e17 in magnitude, ax = |x|; returns its length (at most 24
 * characters, and it writes no further). Not inlined, so that zeros save its frame. */
__attribute__((noinline)) static int format_normal(double x, double ax, char *out)
{
    uint64_t bits;
    memcpy(&bits, &ax, sizeof bits);
    int biased = (int)(bits >> 52);                  /* normal here */
    uint64_t m = (bits & ((1ULL << 52) - 1)) | (1ULL << 52);
    int e = biased - 1075;                           /* ax = m * 2^e */
    int X = decimal_exponent(ax, biased - 1023);
    int q = 16 - X;
    uint64_t d = q <= 27 ? scaled(m, e, q)
                 : q <= 54 ? scaled_128(m, e, q) : scaled_wide(m, e, q);
    if (d == P10_17) { d = P10_16; X += 1; }         /* rounding carried into a new digit */

    /* the digits D[0..16]: D[0..7] in the bytes of c0, D[8..15] in c1, D[16] in c2 */
    uint32_t head = (uint32_t)(d / 1000000000), tail = (uint32_t)(d % 1000000000);
    uint32_t last = tail % 10;
    uint64_t b0 = digit_bytes(head), b1 = digit_bytes(tail / 10);
    /* %g drops trailing zeros; a zero digit is a zero byte, and the last digits are the high
     * bytes (b0 holds D[0] > 0) */
    int nd = last ? 17 : b1 ? 16 - __builtin_clzll(b1) / 8 : 8 - __builtin_clzll(b0) / 8;
    uint64_t c0 = b0 + ASCII_ZEROS, c1 = b1 + ASCII_ZEROS, c2 = last + '0';

    char *o = out;
    *o = '-';
    o += x < 0;
    if (X < 0 && X >= -4) {                          /* 0.000ddd */
        store64(o, 0x3030303030302E30ULL);           /* "0.000000" */
        o += 1 - X;
        store64(o, c0);
        store64(o + 8, c1);
        o[16] = (char)c2;
        return (int)(o + nd - out);
    }
    /* ddd.ddd for X >= 0, d.ddde-XX below 1e-4: the point after the first `point` digits,
     * none when no digit follows it */
    int point = X >= 0 ? X + 1 : 1;
    uint64_t s0 = c0 << 8, s1 = c1 << 8 | c0 >> 56, s2 = c2 << 8 | c1 >> 56;
    store64(o, with_point(c0, s0, point));
    store64(o + 8, with_point(c1, s1, point - 8));
    uint64_t end = with_point(c2, s2, point - 16);
    o[16] = (char)end;
    o[17] = (char)(end >> 8);
    o += nd > point ? nd + 1 : point;
    if (X < 0) o += negative_exponent(o, -X);
    return (int)(o - out);
}

/* One number; returns its length (at most 24 characters; it writes at most 25 bytes, the
 * terminating zero of snprintf included). */
static inline int format17(double x, char *out)
{
    double ax = fabs(x);
    if (ax == 0) {
        if (signbit(x)) { memcpy(out, "-0", 2); return 2; }
        *out = '0';
        return 1;
    }
    if (ax >= DBL_MIN && ax < 1e17) return format_normal(x, ax, out);
    return slow(x, out);
}

/* Rows "t,v1,...,vn\n" for times[r], rows[r*ncols ...] into out; the bytes written.
 * out must hold nrows * (ncols + 1) * 25 bytes: a number and its separator take at most 25, and
 * a number writes at most 25 bytes from where it starts, so nothing is written past the end. */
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
