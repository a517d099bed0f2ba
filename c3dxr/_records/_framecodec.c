/* Compiled frame codec: the data section's words decoded in tight loops.
 *
 * The numpy functions of c3dxr/_records/frames.py define what every function here computes;
 * this module computes the same values, bit for bit, without the temporaries and repeated
 * passes that numpy needs (the tests compare the two on every corpus file and on generated
 * words).  It is optional: when it is not built, or C3DXR_NO_FRAMECODEC=1 is set, frames.py
 * uses its numpy code.
 *
 * Stored words reach it as strided buffers (views of the memory-mapped file), described by a
 * word kind and a byte-swap flag:
 *   KIND_INT16   16-bit two's complement integer
 *   KIND_UINT16  16-bit unsigned integer (analog samples of ANALOG:FORMAT UNSIGNED)
 *   KIND_IEEE    IEEE 754 single
 *   KIND_VAX     DEC VAX F_floating: two little-endian 16-bit words, the first holding the
 *                sign, the 8-bit exponent (bias 128, hidden bit 0.1) and the top fraction bits
 * The swap flag says that the words' byte order is not the host's (for VAX words: that the host
 * is big-endian, as VAX words are read as little-endian 32-bit integers).  Outputs are
 * C-contiguous and written in full.  The GIL is released during the loops.
 *
 * Points: point_coordinates works out X, Y, Z and, in the same pass, each record's packed word,
 * the int16 ``mask << 8 | residual byte`` (-1 for an invalid point); residuals and camera masks
 * are then made from the words, which lazy.py keeps for the block (point_words makes them
 * alone).  Native-order records go four points at a time with SSE2 (x86-64), in both
 * directions; 16-bit analog samples encode eight at a time.  Elsewhere (ARM, or a build with
 * -DC3DXR_SCALAR) scalar loops compute the same values.
 *
 * It compiles with GCC, Clang and MSVC (setup.py chooses each one's flags).  Floating-point
 * contraction must stay off (no fused multiply-add: numpy rounds each step).
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Portable across GCC, Clang and MSVC: the compiler's spelling of a forced inline and of a
 * 32-bit byte swap (a plain shift-and-mask elsewhere, which compilers also turn into one
 * instruction). */
#if defined(_MSC_VER)
#include <stdlib.h>
#define INLINE static __forceinline
#define BSWAP32(v) _byteswap_ulong(v)
#elif defined(__GNUC__) || defined(__clang__)
#define INLINE static inline __attribute__((always_inline))
#define BSWAP32(v) __builtin_bswap32(v)
#else
#define INLINE static inline
#define BSWAP32(v) ((((v) & 0xFFu) << 24) | (((v) & 0xFF00u) << 8) | (((v) >> 8) & 0xFF00u) | ((v) >> 24))
#endif

/* The SSE2 loops: on x86-64 (every such processor has SSE2; MSVC says so with _M_X64 rather
 * than __SSE2__) and on 32-bit x86 built for it.  C3DXR_SCALAR (``-DC3DXR_SCALAR``) leaves them
 * out, so that the scalar loops that ARM and other processors run can be tested on x86 too. */
#if !defined(C3DXR_SCALAR) && (defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2))
#define USE_SSE2 1
#else
#define USE_SSE2 0
#endif

enum { KIND_INT16 = 0, KIND_UINT16 = 1, KIND_IEEE = 2, KIND_VAX = 3 };

INLINE uint16_t load16(const char *p, int swap) {
    uint16_t v;
    memcpy(&v, p, 2);
    return swap ? (uint16_t)((v >> 8) | (v << 8)) : v;
}

INLINE uint32_t load32(const char *p, int swap) {
    uint32_t v;
    memcpy(&v, p, 4);
    return swap ? BSWAP32(v) : v;
}

INLINE float bits_to_float(uint32_t bits) {
    float f;
    memcpy(&f, &bits, 4);
    return f;
}

/* A VAX F word (stored bytes b0 b1 b2 b3 read little-endian) as the nearest float32: exactly
 * for exponents >= 3 (the IEEE exponent is two less), rounded through double below that, where
 * the value is a float32 subnormal.  Exponent 0 is zero, or with the sign set a reserved
 * operand, returned as NaN. */
INLINE float vax_to_float32(uint32_t raw) {
    uint32_t high = raw & 0xFFFF, low = raw >> 16;
    uint32_t sign = high >> 15, exponent = (high >> 7) & 0xFF;
    uint32_t fraction = ((high & 0x7F) << 16) | low;
    if (exponent == 0)
        return sign ? NAN : 0.0f;
    if (exponent >= 3)
        return bits_to_float((sign << 31) | ((exponent - 2) << 23) | fraction);
    double value = ldexp((double)(fraction | 0x800000u), (int)exponent - 129 - 23);
    return (float)(sign ? -value : value);
}

INLINE float load_float(const char *p, int kind, int swap) {
    switch (kind) {
    case KIND_INT16: return (float)(int16_t)load16(p, swap);
    case KIND_UINT16: return (float)load16(p, swap);
    case KIND_IEEE: return bits_to_float(load32(p, swap));
    default: return vax_to_float32(load32(p, swap));
    }
}

/* The packed word of a point as frames.py's point_words defines it: mask << 8 | residual byte
 * (bit 15 clear) for a valid point, -1 for an invalid one.  Float storage holds the int16 word
 * as a float: negative (> -1 counts as 0) is invalid, and so is 32768..65535, the word written
 * unsigned; beyond 16 bits only the sign counts, and the word is truncated as numpy's int32
 * cast truncates (2**31 and above give the cast's 0x80000000, whose packed bits are 0).  A
 * point whose X, Y, Z (scaled, for integer storage) are not all finite is invalid too.
 * Written without branches, so that the compiler vectorises the loops that call it. */
INLINE int16_t packed_word(float x, float y, float z, float w, int16_t iw, int is_int) {
    int finite = (fabsf(x) <= FLT_MAX) & (fabsf(y) <= FLT_MAX) & (fabsf(z) <= FLT_MAX);
    if (is_int)
        return (finite & (iw >= 0)) ? iw : -1;
    int valid = finite & (w > -1.0f) & ((w < 32768.0f) | (w >= 65536.0f));
    float clipped = w < 0.0f ? 0.0f : w;
    clipped = clipped < 2147483648.0f ? clipped : 0.0f;
    return valid ? (int16_t)((int32_t)clipped & 0x7FFF) : -1;
}

typedef struct {
    Py_buffer view;
    int held;
} Buffer;

static void release(Buffer *b) {
    if (b->held)
        PyBuffer_Release(&b->view);
    b->held = 0;
}

/* release() of up to four buffers (NULL for none). */
static void release_all(Buffer *a, Buffer *b, Buffer *c, Buffer *d) {
    Buffer *buffers[] = {a, b, c, d};
    for (int i = 0; i < 4; i++)
        if (buffers[i])
            release(buffers[i]);
}

/* A C-contiguous buffer of exactly `count` items of `itemsize` bytes (writable for an output),
 * or None, which leaves `b` unheld. */
static int get_contiguous(PyObject *obj, Buffer *b, Py_ssize_t count, Py_ssize_t itemsize, const char *name,
                          int writable) {
    b->held = 0;
    if (obj == Py_None)
        return 0;
    if (PyObject_GetBuffer(obj, &b->view, (writable ? PyBUF_WRITABLE : 0) | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    b->held = 1;
    if (b->view.itemsize != itemsize || b->view.len != count * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zd bytes, got %zd bytes of %zd-byte items", name,
                     count, itemsize, b->view.len, b->view.itemsize);
        release(b);
        return -1;
    }
    return 0;
}

/* A stored-words argument: a strided 3-D buffer of 2- or 4-byte items. */
static int get_words(PyObject *obj, Buffer *b, Py_ssize_t itemsize, const char *name) {
    b->held = 0;
    if (PyObject_GetBuffer(obj, &b->view, PyBUF_RECORDS_RO) < 0)
        return -1;
    b->held = 1;
    if (b->view.ndim != 3 || b->view.itemsize != itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected a 3-D buffer of %zd-byte words", name, itemsize);
        release(b);
        return -1;
    }
    return 0;
}

static Py_ssize_t word_size(int kind) { return kind == KIND_INT16 || kind == KIND_UINT16 ? 2 : 4; }

static int check_kind(int kind, int allow_unsigned) {
    if (kind < 0 || kind > KIND_VAX || (kind == KIND_UINT16 && !allow_unsigned)) {
        PyErr_Format(PyExc_ValueError, "unknown word kind %d", kind);
        return -1;
    }
    return 0;
}

/* One point record of any word kind: X, Y, Z (scaled, for integer storage) into xyz, NaN if the
 * point is invalid; returns its packed word. */
INLINE int16_t decode_record(const char *record, Py_ssize_t s2, int kind, int swap, float magnitude, float *xyz) {
    int is_int = kind == KIND_INT16;
    float x = load_float(record, kind, swap), y = load_float(record + s2, kind, swap),
          z = load_float(record + 2 * s2, kind, swap), w = 0.0f;
    int16_t iw = 0;
    if (is_int) {
        x *= magnitude;
        y *= magnitude;
        z *= magnitude;
        iw = (int16_t)load16(record + 3 * s2, swap);
    } else {
        w = load_float(record + 3 * s2, kind, swap);
    }
    int16_t word = packed_word(x, y, z, w, iw, is_int);
    xyz[0] = word < 0 ? NAN : x;
    xyz[1] = word < 0 ? NAN : y;
    xyz[2] = word < 0 ? NAN : z;
    return word;
}

/* Words (and X, Y, Z unless xyz is NULL) of records of any kind, byte order and strides. */
INLINE void points_any(const char *base, const Py_ssize_t *strides, Py_ssize_t frames, Py_ssize_t points, int kind,
                       int swap, float magnitude, int16_t *words, float *xyz) {
    float ignored[3];
    for (Py_ssize_t f = 0; f < frames; f++) {
        const char *record = base + f * strides[0];
        for (Py_ssize_t p = 0; p < points; p++, record += strides[1]) {
            *words++ = decode_record(record, strides[2], kind, swap, magnitude, xyz ? xyz : ignored);
            if (xyz)
                xyz += 3;
        }
    }
}

#if USE_SSE2
#include <emmintrin.h>

/* The packed words of four points from their X, Y, Z (scaled) and W lanes, as packed_word:
 * int32 lanes, -1 where invalid.  `is_int`: W holds int16 words as int32 lanes (wi). */
INLINE __m128i words4(__m128 x, __m128 y, __m128 z, __m128 w, __m128i wi, int is_int, __m128 *valid_out) {
    const __m128 magnitude_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7FFFFFFF)), largest = _mm_set1_ps(FLT_MAX);
    __m128 valid = _mm_and_ps(_mm_cmple_ps(_mm_and_ps(x, magnitude_mask), largest),
                              _mm_cmple_ps(_mm_and_ps(y, magnitude_mask), largest));
    valid = _mm_and_ps(valid, _mm_cmple_ps(_mm_and_ps(z, magnitude_mask), largest));
    __m128i word;
    if (is_int) {
        valid = _mm_and_ps(valid, _mm_castsi128_ps(_mm_cmpgt_epi32(wi, _mm_set1_epi32(-1))));
        word = wi;
    } else {
        valid = _mm_and_ps(valid, _mm_cmpgt_ps(w, _mm_set1_ps(-1.0f)));
        valid = _mm_and_ps(valid, _mm_or_ps(_mm_cmplt_ps(w, _mm_set1_ps(32768.0f)), _mm_cmpge_ps(w, _mm_set1_ps(65536.0f))));
        __m128 clipped = _mm_max_ps(w, _mm_setzero_ps());
        clipped = _mm_and_ps(clipped, _mm_cmplt_ps(clipped, _mm_set1_ps(2147483648.0f)));
        word = _mm_and_si128(_mm_cvttps_epi32(clipped), _mm_set1_epi32(0x7FFF));
    }
    __m128i keep = _mm_castps_si128(valid);
    *valid_out = valid;
    return _mm_or_si128(_mm_and_si128(keep, word), _mm_andnot_si128(keep, _mm_set1_epi32(-1)));
}

/* Four points' words as int16, and their X, Y, Z (NaN where invalid) as four rows of three. */
INLINE void store4(__m128 x, __m128 y, __m128 z, __m128i word, __m128 valid, int16_t *words, float *xyz) {
    _mm_storel_epi64((__m128i *)words, _mm_packs_epi32(word, word)); /* -1..0x7FFF: packed exactly */
    if (!xyz)
        return;
    const __m128 nan = _mm_set1_ps(NAN);
    x = _mm_or_ps(_mm_and_ps(valid, x), _mm_andnot_ps(valid, nan));
    y = _mm_or_ps(_mm_and_ps(valid, y), _mm_andnot_ps(valid, nan));
    z = _mm_or_ps(_mm_and_ps(valid, z), _mm_andnot_ps(valid, nan));
    __m128 spare = nan;
    _MM_TRANSPOSE4_PS(x, y, z, spare); /* x..spare now hold the rows (x, y, z, -) of points 0..3 */
    _mm_storeu_ps(xyz, x);             /* each row's fourth lane is overwritten by the next row */
    _mm_storeu_ps(xyz + 3, y);
    _mm_storeu_ps(xyz + 6, z);
    _mm_storel_pi((__m64 *)(xyz + 9), spare); /* the last row's x, y and z: not past the fourth point */
    _mm_store_ss(xyz + 11, _mm_movehl_ps(spare, spare));
}

/* Native-order IEEE records packed within each frame, four points at a time. */
INLINE void points_ieee(const char *base, Py_ssize_t s0, Py_ssize_t frames, Py_ssize_t points, int16_t *words,
                        float *xyz) {
    float ignored[3];
    for (Py_ssize_t f = 0; f < frames; f++) {
        const float *r = (const float *)(base + f * s0);
        Py_ssize_t p = 0;
        for (; p + 4 <= points; p += 4, r += 16, words += 4) {
            __m128 x = _mm_loadu_ps(r), y = _mm_loadu_ps(r + 4), z = _mm_loadu_ps(r + 8), w = _mm_loadu_ps(r + 12);
            _MM_TRANSPOSE4_PS(x, y, z, w); /* records (x, y, z, w) of 4 points to lanes */
            __m128 valid;
            __m128i word = words4(x, y, z, w, _mm_setzero_si128(), 0, &valid);
            store4(x, y, z, word, valid, words, xyz);
            if (xyz)
                xyz += 12;
        }
        for (; p < points; p++, r += 4) {
            *words++ = decode_record((const char *)r, 4, KIND_IEEE, 0, 1.0f, xyz ? xyz : ignored);
            if (xyz)
                xyz += 3;
        }
    }
}

/* Native-order int16 records packed within each frame, four points at a time. */
INLINE void points_int16(const char *base, Py_ssize_t s0, Py_ssize_t frames, Py_ssize_t points, float magnitude,
                         int16_t *words, float *xyz) {
    float ignored[3];
    const __m128 scale = _mm_set1_ps(magnitude);
    for (Py_ssize_t f = 0; f < frames; f++) {
        const int16_t *r = (const int16_t *)(base + f * s0);
        Py_ssize_t p = 0;
        for (; p + 4 <= points; p += 4, r += 16, words += 4) {
            __m128i a = _mm_loadu_si128((const __m128i *)r), b = _mm_loadu_si128((const __m128i *)(r + 8));
            __m128i t0 = _mm_unpacklo_epi16(a, b), t1 = _mm_unpackhi_epi16(a, b);
            __m128i xy = _mm_unpacklo_epi16(t0, t1), zw = _mm_unpackhi_epi16(t0, t1); /* x0..x3 y0..y3, z.., w.. */
            /* sign-extended to int32 lanes: each int16 moved to a lane's high half, shifted down */
            __m128i xi = _mm_srai_epi32(_mm_unpacklo_epi16(xy, xy), 16), yi = _mm_srai_epi32(_mm_unpackhi_epi16(xy, xy), 16);
            __m128i zi = _mm_srai_epi32(_mm_unpacklo_epi16(zw, zw), 16), wi = _mm_srai_epi32(_mm_unpackhi_epi16(zw, zw), 16);
            __m128 x = _mm_mul_ps(_mm_cvtepi32_ps(xi), scale), y = _mm_mul_ps(_mm_cvtepi32_ps(yi), scale),
                   z = _mm_mul_ps(_mm_cvtepi32_ps(zi), scale);
            __m128 valid;
            __m128i word = words4(x, y, z, _mm_setzero_ps(), wi, 1, &valid);
            store4(x, y, z, word, valid, words, xyz);
            if (xyz)
                xyz += 12;
        }
        for (; p < points; p++, r += 4) {
            *words++ = decode_record((const char *)r, 2, KIND_INT16, 0, magnitude, xyz ? xyz : ignored);
            if (xyz)
                xyz += 3;
        }
    }
}
#endif

/* The point loops, each specialised with and without X, Y, Z. */
static void decode_point_records(const char *base, const Py_ssize_t *strides, Py_ssize_t frames, Py_ssize_t points,
                                 int kind, int swap, float magnitude, int16_t *words, float *xyz) {
    Py_ssize_t word = word_size(kind);
    int packed = !swap && strides[2] == word && strides[1] == 4 * word;
#if USE_SSE2
    if (packed && kind == KIND_IEEE) {
        if (xyz)
            points_ieee(base, strides[0], frames, points, words, xyz);
        else
            points_ieee(base, strides[0], frames, points, words, NULL);
        return;
    }
    if (packed && kind == KIND_INT16) {
        if (xyz)
            points_int16(base, strides[0], frames, points, magnitude, words, xyz);
        else
            points_int16(base, strides[0], frames, points, magnitude, words, NULL);
        return;
    }
#endif
    (void)packed;
    if (xyz)
        points_any(base, strides, frames, points, kind, swap, magnitude, words, xyz);
    else
        points_any(base, strides, frames, points, kind, swap, magnitude, words, NULL);
}

/* Parses (records, kind, swap, magnitude, words[, xyz]) of point_words and point_coordinates. */
static int get_point_io(PyObject *args, int with_xyz, Buffer *records, Buffer *words, Buffer *xyz, int *kind,
                        int *swap, float *magnitude) {
    PyObject *records_obj, *words_obj, *xyz_obj = Py_None;
    records->held = words->held = xyz->held = 0;
    if (with_xyz ? !PyArg_ParseTuple(args, "OipfOO", &records_obj, kind, swap, magnitude, &words_obj, &xyz_obj)
                 : !PyArg_ParseTuple(args, "OipfO", &records_obj, kind, swap, magnitude, &words_obj))
        return -1;
    if (check_kind(*kind, 0) < 0 || get_words(records_obj, records, word_size(*kind), "records") < 0)
        return -1;
    Py_ssize_t n = records->view.shape[0] * records->view.shape[1];
    if (records->view.shape[2] != 4) {
        PyErr_SetString(PyExc_ValueError, "records: the last dimension must hold the 4 words of a point");
    } else if (get_contiguous(words_obj, words, n, 2, "words", 1) == 0 && !words->held) {
        PyErr_SetString(PyExc_ValueError, "words is required");
    } else if (words->held && get_contiguous(xyz_obj, xyz, 3 * n, 4, "xyz", 1) == 0 && (xyz->held || !with_xyz)) {
        return 0;
    } else if (!PyErr_Occurred()) {
        PyErr_SetString(PyExc_ValueError, "xyz is required");
    }
    release_all(records, words, xyz, NULL);
    return -1;
}

static PyObject *decode_points_call(PyObject *args, int with_xyz) {
    Buffer records = {.held = 0}, words = {.held = 0}, xyz = {.held = 0};
    int kind, swap;
    float magnitude;
    if (get_point_io(args, with_xyz, &records, &words, &xyz, &kind, &swap, &magnitude) < 0)
        return NULL;
    Py_BEGIN_ALLOW_THREADS
    decode_point_records((const char *)records.view.buf, records.view.strides, records.view.shape[0],
                         records.view.shape[1], kind, swap, magnitude, (int16_t *)words.view.buf,
                         xyz.held ? (float *)xyz.view.buf : NULL);
    Py_END_ALLOW_THREADS
    release_all(&records, &words, &xyz, NULL);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(point_words_doc,
             "point_words(records, kind, swap, magnitude, words)\n\n"
             "The packed words of point records (frame, point, 4 words) into words, int16 (frame, point):\n"
             "mask << 8 | residual byte for a valid point, -1 for an invalid one.  Integer X, Y, Z are\n"
             "scaled by magnitude before they are tested for being finite.");

static PyObject *point_words(PyObject *self, PyObject *args) { return decode_points_call(args, 0); }

PyDoc_STRVAR(point_coordinates_doc,
             "point_coordinates(records, kind, swap, magnitude, words, xyz)\n\n"
             "point_words into words, and in the same pass X, Y, Z into xyz, float32 (frame, point, 3):\n"
             "integer words times magnitude, float words as they are, NaN where the point is invalid.");

static PyObject *point_coordinates(PyObject *self, PyObject *args) { return decode_points_call(args, 1); }

PyDoc_STRVAR(word_residuals_doc,
             "word_residuals(words, magnitude, out)\n\n"
             "Residuals from point_words into out, float32: the low byte times magnitude, NaN where the\n"
             "word is negative.");

PyDoc_STRVAR(word_masks_doc,
             "word_masks(words, out)\n\n"
             "Camera masks from point_words into out, uint8: bits 8-14, 0 where the word is negative.");

/* Parses (words, [magnitude,] out) for word_residuals and word_masks. */
static int get_word_io(PyObject *args, int with_magnitude, Buffer *words, Buffer *out, float *magnitude,
                       Py_ssize_t out_itemsize) {
    PyObject *words_obj, *out_obj;
    if (with_magnitude ? !PyArg_ParseTuple(args, "OfO", &words_obj, magnitude, &out_obj)
                       : !PyArg_ParseTuple(args, "OO", &words_obj, &out_obj))
        return -1;
    if (PyObject_GetBuffer(words_obj, &words->view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    words->held = 1;
    if (words->view.itemsize != 2) {
        PyErr_SetString(PyExc_ValueError, "words: expected int16 items");
        release(words);
        return -1;
    }
    if (get_contiguous(out_obj, out, words->view.len / 2, out_itemsize, "out", 1) < 0) {
        release(words);
        return -1;
    }
    return 0;
}

static PyObject *word_residuals(PyObject *self, PyObject *args) {
    Buffer words = {.held = 0}, out = {.held = 0};
    float magnitude;
    if (get_word_io(args, 1, &words, &out, &magnitude, 4) < 0)
        return NULL;
    const int16_t *w = (const int16_t *)words.view.buf;
    float *residual = (float *)out.view.buf;
    Py_ssize_t n = words.view.len / 2;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++)
        residual[i] = w[i] < 0 ? NAN : (float)(w[i] & 0xFF) * magnitude;
    Py_END_ALLOW_THREADS
    release_all(&words, &out, NULL, NULL);
    Py_RETURN_NONE;
}

static PyObject *word_masks(PyObject *self, PyObject *args) {
    Buffer words = {.held = 0}, out = {.held = 0};
    if (get_word_io(args, 0, &words, &out, NULL, 1) < 0)
        return NULL;
    const int16_t *w = (const int16_t *)words.view.buf;
    uint8_t *mask = (uint8_t *)out.view.buf;
    Py_ssize_t n = words.view.len / 2;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++)
        mask[i] = w[i] < 0 ? 0 : (uint8_t)((w[i] >> 8) & 0x7F);
    Py_END_ALLOW_THREADS
    release_all(&words, &out, NULL, NULL);
    Py_RETURN_NONE;
}

/* One native-order word of each kind as a float.  Samples lie wherever the file's bytes put
 * them in the map (a file whose C3D content starts an odd number of bytes in, after leading
 * zero bytes, leaves every word unaligned), so they are read with memcpy, which compilers turn
 * into plain unaligned loads, vectorised as before. */
INLINE float native_float(const char *p) {
    float v;
    memcpy(&v, p, 4);
    return v;
}

INLINE float native_int16(const char *p) {
    int16_t v;
    memcpy(&v, p, 2);
    return (float)v;
}

INLINE float native_uint16(const char *p) {
    uint16_t v;
    memcpy(&v, p, 2);
    return (float)v;
}

/* One (frame, subsample) row of native-order samples packed along the channels, with the
 * offset and factor steps chosen once per call: loops the compiler vectorises. */
#define ANALOG_ROW(NAME, LOAD, SIZE)                                                                               \
    INLINE void NAME(const char *row, Py_ssize_t channels, int subtract, int multiply, const float *off,           \
                     const float *fac, float *dst) {                                                                \
        if (subtract && multiply)                                                                                   \
            for (Py_ssize_t c = 0; c < channels; c++) dst[c] = (LOAD(row + SIZE * c) - off[c]) * fac[c];            \
        else if (subtract)                                                                                          \
            for (Py_ssize_t c = 0; c < channels; c++) dst[c] = LOAD(row + SIZE * c) - off[c];                       \
        else if (multiply)                                                                                          \
            for (Py_ssize_t c = 0; c < channels; c++) dst[c] = LOAD(row + SIZE * c) * fac[c];                       \
        else                                                                                                        \
            for (Py_ssize_t c = 0; c < channels; c++) dst[c] = LOAD(row + SIZE * c);                                \
    }

ANALOG_ROW(row_float, native_float, 4)
ANALOG_ROW(row_int16, native_int16, 2)
ANALOG_ROW(row_uint16, native_uint16, 2)

/* A row of any word kind, byte order and stride. */
INLINE void row_any(const char *row, Py_ssize_t s2, Py_ssize_t channels, int kind, int swap, int subtract,
                    int multiply, const float *off, const float *fac, float *dst) {
    for (Py_ssize_t c = 0; c < channels; c++, row += s2) {
        float v = load_float(row, kind, swap);
        if (subtract) v -= off[c];
        if (multiply) v *= fac[c];
        dst[c] = v;
    }
}

PyDoc_STRVAR(decode_analogs_doc,
             "decode_analogs(samples, kind, swap, offset, factor, out)\n\n"
             "Analog samples (frame, subsample, channel) to float32 in out: the stored value, minus\n"
             "offset (float32 per channel) unless every offset is 0, times factor (float32 per\n"
             "channel) unless every factor is 1, in float32 arithmetic.");

static PyObject *decode_analogs(PyObject *self, PyObject *args) {
    PyObject *samples_obj, *offset_obj, *factor_obj, *out_obj;
    int kind, swap;
    if (!PyArg_ParseTuple(args, "OipOOO", &samples_obj, &kind, &swap, &offset_obj, &factor_obj, &out_obj))
        return NULL;
    if (check_kind(kind, 1) < 0)
        return NULL;
    /* held = 0 until each is got: the error path below releases only what was */
    Buffer samples = {.held = 0}, offset = {.held = 0}, factor = {.held = 0}, out = {.held = 0};
    if (get_words(samples_obj, &samples, word_size(kind), "samples") < 0)
        return NULL;
    Py_ssize_t *shape = samples.view.shape, *strides = samples.view.strides;
    Py_ssize_t frames = shape[0], subsamples = shape[1], channels = shape[2];
    if (get_contiguous(offset_obj, &offset, channels, 4, "offset", 0) < 0 ||
        get_contiguous(factor_obj, &factor, channels, 4, "factor", 0) < 0 ||
        get_contiguous(out_obj, &out, frames * subsamples * channels, 4, "out", 1) < 0 || !out.held || !offset.held ||
        !factor.held) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "offset, factor and out are required");
        release_all(&samples, &offset, &factor, &out);
        return NULL;
    }
    const float *off = (const float *)offset.view.buf, *fac = (const float *)factor.view.buf;
    float *dst = (float *)out.view.buf;
    const char *base = (const char *)samples.view.buf;
    Py_ssize_t s0 = strides[0], s1 = strides[1], s2 = strides[2];
    int subtract = 0, multiply = 0;
    for (Py_ssize_t c = 0; c < channels; c++) {
        subtract |= off[c] != 0.0f;
        multiply |= fac[c] != 1.0f;
    }

    int packed = !swap && s2 == word_size(kind) && kind != KIND_VAX;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t f = 0; f < frames; f++) {
        for (Py_ssize_t s = 0; s < subsamples; s++, dst += channels) {
            const char *row = base + f * s0 + s * s1;
            if (packed && kind == KIND_IEEE)
                row_float(row, channels, subtract, multiply, off, fac, dst);
            else if (packed && kind == KIND_INT16)
                row_int16(row, channels, subtract, multiply, off, fac, dst);
            else if (packed)
                row_uint16(row, channels, subtract, multiply, off, fac, dst);
            else
                row_any(row, s2, channels, kind, swap, subtract, multiply, off, fac, dst);
        }
    }
    Py_END_ALLOW_THREADS

    release_all(&samples, &offset, &factor, &out);
    Py_RETURN_NONE;
}

/* -- encoding: the inverses, for frames.py's encode_points and encode_analogs --------------- */

INLINE void store16(char *p, uint16_t v, int swap) {
    if (swap)
        v = (uint16_t)((v >> 8) | (v << 8));
    memcpy(p, &v, 2);
}

INLINE void store_float(char *p, float f, int swap) {
    uint32_t v;
    memcpy(&v, &f, 4);
    if (swap)
        v = BSWAP32(v);
    memcpy(p, &v, 4);
}

/* rintf (round half to even, in the default rounding mode) written so that loops calling it
 * vectorise without SSE4.1: below 2**23 adding and subtracting 2**23 leaves the nearest
 * integer, above it every float is one already; NaN and infinities pass through. */
INLINE float round_even(float x) {
    float a = fabsf(x);
    float r = a < 8388608.0f ? (a + 8388608.0f) - 8388608.0f : a;
    return copysignf(r, x);
}

/* A writable strided 3-D buffer of 2- or 4-byte items (the frames' fields). */
static int get_target(PyObject *obj, Buffer *b, Py_ssize_t itemsize, const char *name) {
    b->held = 0;
    if (PyObject_GetBuffer(obj, &b->view, PyBUF_RECORDS) < 0)
        return -1;
    b->held = 1;
    if (b->view.ndim != 3 || b->view.itemsize != itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected a 3-D buffer of %zd-byte words", name, itemsize);
        release(b);
        return -1;
    }
    return 0;
}

/* One point's record, as frames.py's encode_points defines it: W = mask << 8 | residual byte (the
 * residual over `divisor`, rounded half to even, clamped to 0..255, 0 if NaN) when X, Y,
 * Z are all finite, else 0, 0, 0 and W = -1; integer X, Y, Z rounded from value / magnitude,
 * 0 where outside -32768..32767.  Returns whether every integer coordinate fitted. */
INLINE int encode_record(const float *xyz, float residual, uint8_t mask, int is_int, int swap, float magnitude,
                         float divisor, char *record, Py_ssize_t s2) {
    int valid = (fabsf(xyz[0]) <= FLT_MAX) & (fabsf(xyz[1]) <= FLT_MAX) & (fabsf(xyz[2]) <= FLT_MAX);
    float rr = round_even(residual / divisor);
    float r = rr > 0.0f ? (rr > 255.0f ? 255.0f : rr) : 0.0f; /* NaN compares false: 0 */
    int32_t word = valid ? (int32_t)(mask & 0x7F) << 8 | (int32_t)r : -1;
    if (!is_int) {
        for (int k = 0; k < 3; k++)
            store_float(record + k * s2, valid ? xyz[k] : 0.0f, swap);
        store_float(record + 3 * s2, (float)word, swap);
        return 1;
    }
    int fits = 1;
    for (int k = 0; k < 3; k++) {
        float stored = valid ? round_even(xyz[k] / magnitude) : 0.0f;
        int in_range = stored >= -32768.0f && stored <= 32767.0f;
        fits &= in_range;
        store16(record + k * s2, (uint16_t)(int16_t)(in_range ? stored : 0.0f), swap);
    }
    store16(record + 3 * s2, (uint16_t)(int16_t)word, swap);
    return fits;
}

#if USE_SSE2
/* Each 16-bit lane's bytes swapped. */
INLINE __m128i swap16x8(__m128i v) { return _mm_or_si128(_mm_slli_epi16(v, 8), _mm_srli_epi16(v, 8)); }

/* Where int32 lanes lie in low..high. */
INLINE __m128i within(__m128i q, int32_t low, int32_t high) {
    return _mm_and_si128(_mm_cmpgt_epi32(q, _mm_set1_epi32(low - 1)), _mm_cmplt_epi32(q, _mm_set1_epi32(high + 1)));
}

/* Four points' records as encode_record writes them, from their X, Y, Z (12 floats), residuals
 * and masks, into native IEEE or (either byte order) int16 records side by side.  Rounding
 * is _mm_cvtps_epi32's, half to even in the default rounding mode like round_even; values
 * past the int32 range become 0x80000000, outside the int16 range.  Returns a non-zero
 * movemask where a valid point's coordinate did not fit. */
INLINE int encode4(const float *xyz, const float *residual, const uint8_t *mask, int is_int, int swap,
                   __m128 magnitude, __m128 divisor, char *records) {
    const __m128 magnitude_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7FFFFFFF)), largest = _mm_set1_ps(FLT_MAX);
    __m128 a = _mm_loadu_ps(xyz), b = _mm_loadu_ps(xyz + 4), c = _mm_loadu_ps(xyz + 8);
    /* x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3 to lanes of x, y and z */
    __m128 t0 = _mm_shuffle_ps(b, c, _MM_SHUFFLE(2, 1, 3, 2)); /* x2 y2 x3 y3 */
    __m128 t1 = _mm_shuffle_ps(a, b, _MM_SHUFFLE(1, 0, 2, 1)); /* y0 z0 y1 z1 */
    __m128 x = _mm_shuffle_ps(a, t0, _MM_SHUFFLE(2, 0, 3, 0));
    __m128 y = _mm_shuffle_ps(t1, t0, _MM_SHUFFLE(3, 1, 2, 0));
    __m128 z = _mm_shuffle_ps(t1, c, _MM_SHUFFLE(3, 0, 3, 1));
    __m128 valid = _mm_and_ps(_mm_cmple_ps(_mm_and_ps(x, magnitude_mask), largest),
                              _mm_cmple_ps(_mm_and_ps(y, magnitude_mask), largest));
    valid = _mm_and_ps(valid, _mm_cmple_ps(_mm_and_ps(z, magnitude_mask), largest));
    __m128i keep = _mm_castps_si128(valid);

    __m128 rr = _mm_div_ps(_mm_loadu_ps(residual), divisor);
    __m128 r_number = _mm_cmpord_ps(rr, rr);
    rr = _mm_max_ps(_mm_min_ps(rr, _mm_set1_ps(255.0f)), _mm_setzero_ps()); /* NaN: masked out next */
    __m128i r = _mm_and_si128(_mm_cvtps_epi32(rr), _mm_castps_si128(r_number));
    int32_t four_masks;
    memcpy(&four_masks, mask, 4);
    __m128i m = _mm_unpacklo_epi8(_mm_cvtsi32_si128(four_masks), _mm_setzero_si128());
    m = _mm_and_si128(_mm_unpacklo_epi16(m, _mm_setzero_si128()), _mm_set1_epi32(0x7F));
    __m128i word = _mm_or_si128(_mm_slli_epi32(m, 8), r);
    word = _mm_or_si128(_mm_and_si128(keep, word), _mm_andnot_si128(keep, _mm_set1_epi32(-1)));

    if (!is_int) {
        __m128 w = _mm_cvtepi32_ps(word);
        x = _mm_and_ps(x, valid);
        y = _mm_and_ps(y, valid);
        z = _mm_and_ps(z, valid);
        _MM_TRANSPOSE4_PS(x, y, z, w);
        _mm_storeu_ps((float *)records, x);
        _mm_storeu_ps((float *)records + 4, y);
        _mm_storeu_ps((float *)records + 8, z);
        _mm_storeu_ps((float *)records + 12, w);
        return 0;
    }
    __m128i qx = _mm_cvtps_epi32(_mm_div_ps(x, magnitude)), qy = _mm_cvtps_epi32(_mm_div_ps(y, magnitude)),
            qz = _mm_cvtps_epi32(_mm_div_ps(z, magnitude));
    __m128i fit_x = within(qx, -32768, 32767), fit_y = within(qy, -32768, 32767), fit_z = within(qz, -32768, 32767);
    __m128i misfit = _mm_andnot_si128(_mm_and_si128(fit_x, _mm_and_si128(fit_y, fit_z)), keep);
    qx = _mm_and_si128(qx, _mm_and_si128(fit_x, keep));
    qy = _mm_and_si128(qy, _mm_and_si128(fit_y, keep));
    qz = _mm_and_si128(qz, _mm_and_si128(fit_z, keep));
    __m128i xy = _mm_packs_epi32(qx, qy), zw = _mm_packs_epi32(qz, word); /* x0..x3 y0..y3 | z0..z3 w0..w3 */
    __m128i xz = _mm_unpacklo_epi16(xy, zw), yw = _mm_unpackhi_epi16(xy, zw);
    __m128i first = _mm_unpacklo_epi16(xz, yw), second = _mm_unpackhi_epi16(xz, yw);
    if (swap) {
        first = swap16x8(first);
        second = swap16x8(second);
    }
    _mm_storeu_si128((__m128i *)records, first);
    _mm_storeu_si128((__m128i *)records + 1, second);
    return _mm_movemask_epi8(misfit);
}
#endif

/* encode_points' loop for one word kind and byte order; returns whether every integer
 * coordinate fitted.  Records packed within each frame (native IEEE, int16 in either order)
 * go four points at a time. */
INLINE int encode_point_records(const float *xyz, const float *residual, const uint8_t *mask, int kind, int swap,
                                float magnitude, char *base, const Py_ssize_t *strides, Py_ssize_t frames,
                                Py_ssize_t points) {
    int fits = 1, is_int = kind == KIND_INT16;
    float divisor = magnitude != 0.0f ? magnitude : 1.0f; /* a residual over 1 is itself, NaN included */
    int packed = strides[2] == word_size(kind) && strides[1] == 4 * word_size(kind) && (is_int || !swap);
    for (Py_ssize_t f = 0; f < frames; f++) {
        char *record = base + f * strides[0];
        Py_ssize_t p = 0;
#if USE_SSE2
        if (packed) {
            const __m128 m = _mm_set1_ps(magnitude), d = _mm_set1_ps(divisor);
            int misfit = 0;
            for (; p + 4 <= points; p += 4, xyz += 12, residual += 4, mask += 4, record += 4 * strides[1])
                misfit |= encode4(xyz, residual, mask, is_int, swap, m, d, record);
            fits &= !misfit;
        }
#endif
        (void)packed;
        for (; p < points; p++, xyz += 3, residual++, mask++, record += strides[1])
            fits &= encode_record(xyz, *residual, *mask, is_int, swap, magnitude, divisor, record, strides[2]);
    }
    return fits;
}

PyDoc_STRVAR(encode_points_doc,
             "encode_points(xyz, residuals, masks, kind, swap, magnitude, records) -> bool\n\n"
             "Points into records (frame, point, 4 words; IEEE or int16 kinds): a point with X, Y, Z\n"
             "all finite gets W = mask << 8 | residual byte (the residual over magnitude, rounded\n"
             "half to even, clamped to 0..255, NaN 0), integer X, Y, Z rounded from value /\n"
             "magnitude; any other point 0, 0, 0 and W = -1.  xyz float32 (frame, point, 3), residuals float32 and masks uint8\n"
             "(frame, point).  False (records then partly written) when an integer coordinate falls\n"
             "outside -32768..32767.");

static PyObject *encode_points(PyObject *self, PyObject *args) {
    PyObject *xyz_obj, *residuals_obj, *masks_obj, *records_obj;
    int kind, swap;
    float magnitude;
    if (!PyArg_ParseTuple(args, "OOOipfO", &xyz_obj, &residuals_obj, &masks_obj, &kind, &swap, &magnitude,
                          &records_obj))
        return NULL;
    if (kind != KIND_IEEE && kind != KIND_INT16) {
        PyErr_Format(PyExc_ValueError, "encode_points writes IEEE or int16 words, not kind %d", kind);
        return NULL;
    }
    Buffer records, xyz = {.held = 0}, residuals = {.held = 0}, masks = {.held = 0};
    if (get_target(records_obj, &records, word_size(kind), "records") < 0)
        return NULL;
    Py_ssize_t frames = records.view.shape[0], points = records.view.shape[1], n = frames * points;
    int ok = records.view.shape[2] == 4;
    if (!ok)
        PyErr_SetString(PyExc_ValueError, "records: the last dimension must hold the 4 words of a point");
    ok = ok && get_contiguous(xyz_obj, &xyz, 3 * n, 4, "xyz", 0) == 0 && xyz.held;
    ok = ok && get_contiguous(residuals_obj, &residuals, n, 4, "residuals", 0) == 0 && residuals.held;
    ok = ok && get_contiguous(masks_obj, &masks, n, 1, "masks", 0) == 0 && masks.held;
    if (!ok) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "xyz, residuals and masks are required");
        release_all(&records, &xyz, &residuals, &masks);
        return NULL;
    }
    const float *v = (const float *)xyz.view.buf, *res = (const float *)residuals.view.buf;
    const uint8_t *mask = (const uint8_t *)masks.view.buf;
    char *base = (char *)records.view.buf;
    const Py_ssize_t *strides = records.view.strides;
    int fits = 1;

    Py_BEGIN_ALLOW_THREADS
    switch (kind * 2 + swap) { /* constant kind and byte order: each case its own loop */
    case KIND_IEEE * 2: fits = encode_point_records(v, res, mask, KIND_IEEE, 0, magnitude, base, strides, frames, points); break;
    case KIND_IEEE * 2 + 1: fits = encode_point_records(v, res, mask, KIND_IEEE, 1, magnitude, base, strides, frames, points); break;
    case KIND_INT16 * 2: fits = encode_point_records(v, res, mask, KIND_INT16, 0, magnitude, base, strides, frames, points); break;
    default: fits = encode_point_records(v, res, mask, KIND_INT16, 1, magnitude, base, strides, frames, points); break;
    }
    Py_END_ALLOW_THREADS

    release_all(&records, &xyz, &residuals, &masks);
    return PyBool_FromLong(fits);
}

#if USE_SSE2
/* Eight samples of a row into native or swapped 16-bit words, as encode_samples' scalar loop
 * computes them (cvtps rounding as in encode4); returns a non-zero movemask where one did not
 * fit the kind's range. */
INLINE int encode8(const float *v, const float *fac, const float *off32, int is_unsigned, int swap, int identity,
                   char *sample) {
    __m128i q[2], fit[2];
    for (int h = 0; h < 2; h++) {
        __m128 x = _mm_loadu_ps(v + 4 * h);
        if (!identity)
            x = _mm_add_ps(_mm_div_ps(x, _mm_loadu_ps(fac + 4 * h)), _mm_loadu_ps(off32 + 4 * h));
        x = _mm_and_ps(x, _mm_cmpeq_ps(x, x)); /* NaN stores 0 */
        q[h] = _mm_cvtps_epi32(x);
        fit[h] = is_unsigned ? within(q[h], 0, 65535) : within(q[h], -32768, 32767);
        q[h] = _mm_and_si128(q[h], fit[h]);
        if (is_unsigned) /* 0..65535 moved to the int16 range, packed, moved back */
            q[h] = _mm_sub_epi32(q[h], _mm_set1_epi32(32768));
    }
    __m128i words = _mm_packs_epi32(q[0], q[1]);
    if (is_unsigned)
        words = _mm_xor_si128(words, _mm_set1_epi16((short)0x8000));
    if (swap)
        words = swap16x8(words);
    _mm_storeu_si128((__m128i *)sample, words);
    return _mm_movemask_epi8(_mm_andnot_si128(_mm_and_si128(fit[0], fit[1]), _mm_set1_epi32(-1)));
}
#endif

/* encode_analogs' loop for one word kind, byte order and identity; returns whether every
 * integer sample fitted.  off32 is the offset as float32, what integer storage adds.  16-bit
 * words side by side (in either byte order) go eight at a time. */
INLINE int encode_samples(const float *v, int kind, int swap, int identity, const double *off, const float *off32,
                          const float *fac, char *base, const Py_ssize_t *strides, Py_ssize_t frames,
                          Py_ssize_t subsamples, Py_ssize_t channels) {
    float low = kind == KIND_UINT16 ? 0.0f : -32768.0f, high = kind == KIND_UINT16 ? 65535.0f : 32767.0f;
    int fits = 1, packed = strides[2] == word_size(kind);
    for (Py_ssize_t f = 0; f < frames; f++) {
        for (Py_ssize_t s = 0; s < subsamples; s++, v += channels) {
            char *sample = base + f * strides[0] + s * strides[1];
            if (kind == KIND_IEEE && identity && packed && !swap) { /* the values are the stored words */
                memcpy(sample, v, channels * sizeof(float));
                continue;
            }
            if (kind == KIND_IEEE) {
                for (Py_ssize_t c = 0; c < channels; c++, sample += strides[2])
                    store_float(sample, identity ? v[c] : (float)((double)v[c] / (double)fac[c] + off[c]), swap);
                continue;
            }
            Py_ssize_t c = 0;
#if USE_SSE2
            if (packed) {
                int misfit = 0;
                for (; c + 8 <= channels; c += 8, sample += 16)
                    misfit |= encode8(v + c, fac + c, off32 + c, kind == KIND_UINT16, swap, identity, sample);
                fits &= !misfit;
            }
#endif
            for (; c < channels; c++, sample += strides[2]) {
                float q = identity ? v[c] : v[c] / fac[c] + off32[c];
                q = round_even(isnan(q) ? 0.0f : q);
                int in_range = q >= low && q <= high;
                fits &= in_range;
                q = in_range ? q : 0.0f;
                store16(sample, kind == KIND_UINT16 ? (uint16_t)q : (uint16_t)(int16_t)q, swap);
            }
        }
    }
    return fits;
}

PyDoc_STRVAR(encode_analogs_doc,
             "encode_analogs(values, kind, swap, identity, offset, factor, records) -> bool\n\n"
             "Physical analog values (float32, frame x subsample x channel, C-contiguous) into the\n"
             "frames' samples (IEEE, int16 or uint16 kinds).  Unless identity, float storage stores\n"
             "value / factor + offset in double, rounded to float32; integer storage computes\n"
             "value / factor + offset in float32, a NaN stores 0, rounds half to even.  offset is\n"
             "float64 per channel, factor float32 per channel.  False (samples then partly written)\n"
             "when an integer sample falls outside the kind's range.");

static PyObject *encode_analogs(PyObject *self, PyObject *args) {
    PyObject *values_obj, *offset_obj, *factor_obj, *samples_obj;
    int kind, swap, identity;
    if (!PyArg_ParseTuple(args, "OippOOO", &values_obj, &kind, &swap, &identity, &offset_obj, &factor_obj,
                          &samples_obj))
        return NULL;
    if (kind == KIND_VAX || check_kind(kind, 1) < 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "encode_analogs writes IEEE or 16-bit integer words");
        return NULL;
    }
    Buffer samples, values = {.held = 0}, offset = {.held = 0}, factor = {.held = 0};
    if (get_target(samples_obj, &samples, word_size(kind), "samples") < 0)
        return NULL;
    Py_ssize_t frames = samples.view.shape[0], subsamples = samples.view.shape[1], channels = samples.view.shape[2];
    int ok = get_contiguous(values_obj, &values, frames * subsamples * channels, 4, "values", 0) == 0 && values.held;
    ok = ok && get_contiguous(offset_obj, &offset, channels, 8, "offset", 0) == 0 && offset.held;
    ok = ok && get_contiguous(factor_obj, &factor, channels, 4, "factor", 0) == 0 && factor.held;
    if (!ok) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "values, offset and factor are required");
        release_all(&samples, &values, &offset, &factor);
        return NULL;
    }
    const float *v = (const float *)values.view.buf, *fac = (const float *)factor.view.buf;
    const double *off = (const double *)offset.view.buf;
    char *base = (char *)samples.view.buf;
    const Py_ssize_t *strides = samples.view.strides;
    int fits = 1;
    float *off32 = PyMem_Malloc((channels ? channels : 1) * sizeof(float));
    if (off32 == NULL) {
        release_all(&samples, &values, &offset, &factor);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t c = 0; c < channels; c++)
        off32[c] = (float)off[c];

    Py_BEGIN_ALLOW_THREADS
    switch (kind * 4 + swap * 2 + identity) { /* constant kind, byte order and identity: a loop each */
#define ANALOG_CASE(KIND, SWAP, IDENTITY)                                                                         \
    case KIND * 4 + SWAP * 2 + IDENTITY:                                                                         \
        fits = encode_samples(v, KIND, SWAP, IDENTITY, off, off32, fac, base, strides, frames, subsamples, channels); \
        break;
        ANALOG_CASE(KIND_IEEE, 0, 0) ANALOG_CASE(KIND_IEEE, 0, 1) ANALOG_CASE(KIND_IEEE, 1, 0) ANALOG_CASE(KIND_IEEE, 1, 1)
        ANALOG_CASE(KIND_INT16, 0, 0) ANALOG_CASE(KIND_INT16, 0, 1) ANALOG_CASE(KIND_INT16, 1, 0)
        ANALOG_CASE(KIND_INT16, 1, 1) ANALOG_CASE(KIND_UINT16, 0, 0) ANALOG_CASE(KIND_UINT16, 0, 1)
        ANALOG_CASE(KIND_UINT16, 1, 0) ANALOG_CASE(KIND_UINT16, 1, 1)
#undef ANALOG_CASE
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(off32);

    release_all(&samples, &values, &offset, &factor);
    return PyBool_FromLong(fits);
}

static PyMethodDef methods[] = {
    {"point_words", point_words, METH_VARARGS, point_words_doc},
    {"point_coordinates", point_coordinates, METH_VARARGS, point_coordinates_doc},
    {"word_residuals", word_residuals, METH_VARARGS, word_residuals_doc},
    {"word_masks", word_masks, METH_VARARGS, word_masks_doc},
    {"decode_analogs", decode_analogs, METH_VARARGS, decode_analogs_doc},
    {"encode_points", encode_points, METH_VARARGS, encode_points_doc},
    {"encode_analogs", encode_analogs, METH_VARARGS, encode_analogs_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_framecodec", "Compiled frame codec of c3dxr (see c3dxr/_records/frames.py).", -1, methods,
};

PyMODINIT_FUNC PyInit__framecodec(void) {
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    if (PyModule_AddIntConstant(m, "KIND_INT16", KIND_INT16) < 0 || PyModule_AddIntConstant(m, "KIND_UINT16", KIND_UINT16) < 0 ||
        PyModule_AddIntConstant(m, "KIND_IEEE", KIND_IEEE) < 0 || PyModule_AddIntConstant(m, "KIND_VAX", KIND_VAX) < 0 ||
        PyModule_AddStringConstant(m, "LOOPS", USE_SSE2 ? "sse2" : "scalar") < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
