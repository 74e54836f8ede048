/* Shadow rays through Embree's rtcOccluded8 and first-hit queries through rtcIntersect8, eight at a
 * time (raytrace/packet_occlusion.py loads them).
 *
 * embreex traces one ray at a time (rtcOccluded1, rtcIntersect1 in a Cython loop). The bake's rays
 * of one point are consecutive and share their origin, so eight consecutive rays make a coherent
 * packet, and Embree's 8-wide packet traversal answers them in less time than eight single rays;
 * the answers are the same bit for bit (tests/core/test_packet_occlusion.py and
 * tests/core/test_packet_intersect.py).
 *
 * No Embree header is needed: Python hands over the addresses of rtcOccluded8 and rtcIntersect8
 * (from the libembree4 embreex loads) and the RTCScene pointer (read from embreex's EmbreeScene with
 * the layout checks of raytrace/embree_buffers.py). The structs below mirror struct RTCRay8 and
 * RTCHit8 of Embree 4.4's embree4/rtcore_ray.h: structure of arrays, 32-byte aligned, fields in
 * this order.
 */
#include <stdint.h>

#define WIDTH 8

typedef struct {
    float org_x[WIDTH], org_y[WIDTH], org_z[WIDTH], tnear[WIDTH];
    float dir_x[WIDTH], dir_y[WIDTH], dir_z[WIDTH], time[WIDTH];
    float tfar[WIDTH];
    unsigned int mask[WIDTH], id[WIDTH], flags[WIDTH];
} __attribute__((aligned(32))) Ray8;

/* void rtcOccluded8(const int *valid, RTCScene scene, struct RTCRay8 *ray,
 *                   struct RTCOccludedArguments *args); args NULL takes Embree's defaults. */
typedef void (*Occluded8)(const int *valid, void *scene, Ray8 *ray, void *args);

/* The ray embreex's EmbreeScene.run(query='OCCLUDED') sets up for each ray. */
#define TNEAR 0.0f
#define TFAR 1e37f
#define MASK 0xFFFFFFFFu

/* Rays [base, base + 8) of n into one packet, set up as embreex sets up its one ray, and their
 * valid mask; returns how many lanes are used. A last partial packet leaves its unused lanes invalid
 * (valid = 0); they hold a copy of the packet's first ray so that Embree never reads uninitialised
 * floats. Rows of origins and directions are 3 contiguous floats at byte offset i * stride. */
static long fill_packet(Ray8 *ray, int *valid, const char *origins, long origin_stride,
                        const char *directions, long direction_stride, long base, long n)
{
    long used = n - base < WIDTH ? n - base : WIDTH;
    for (int k = 0; k < WIDTH; k++) {
        long i = base + (k < used ? k : 0);
        const float *o = (const float *)(origins + i * origin_stride);
        const float *d = (const float *)(directions + i * direction_stride);
        valid[k] = k < used ? -1 : 0;
        ray->org_x[k] = o[0]; ray->org_y[k] = o[1]; ray->org_z[k] = o[2]; ray->tnear[k] = TNEAR;
        ray->dir_x[k] = d[0]; ray->dir_y[k] = d[1]; ray->dir_z[k] = d[2]; ray->time[k] = 0.0f;
        ray->tfar[k] = TFAR; ray->mask[k] = MASK; ray->id[k] = 0; ray->flags[k] = 0;
    }
    return used;
}

/* blocked[i] = 1 where the ray from origins[i] along directions[i] hits a triangle, else 0.
 *
 * occluded8 : the address of Embree's rtcOccluded8; scene : a committed RTCScene.
 * origins, directions : n rows of 3 float32 each, row i at byte offset i * stride (the bake
 *     passes a view of (n, 4) float32 rows, stride 16); the 3 floats of a row are contiguous.
 * blocked : (n,) uint8, written.
 * A last partial packet leaves its unused lanes invalid (valid = 0); they hold a copy of the
 * packet's first ray so that Embree never reads uninitialised floats.
 * Occluded means tfar < 0 afterwards (Embree 4 sets it to -inf on a hit). */
void shprt_occluded8(void *occluded8, void *scene,
                     const char *origins, long origin_stride,
                     const char *directions, long direction_stride,
                     long n, uint8_t *blocked)
{
    Occluded8 trace = (Occluded8)occluded8;
    Ray8 ray;
    int valid[WIDTH] __attribute__((aligned(32)));
    for (long base = 0; base < n; base += WIDTH) {
        long used = fill_packet(&ray, valid, origins, origin_stride, directions, direction_stride, base, n);
        trace(valid, scene, &ray, 0);
        for (long k = 0; k < used; k++)
            blocked[base + k] = ray.tfar[k] < 0.0f;
    }
}

/* The hit of a packet of 8 rays: struct RTCHit8 of Embree 4.4's embree4/rtcore_ray.h. Ng_x .. geomID
 * are fixed; after them come instID[RTC_MAX_INSTANCE_LEVEL_COUNT][8] and, where Embree was built with
 * RTC_GEOMETRY_INSTANCE_ARRAY (4.3 and later, on by default), instPrimID[RTC_MAX_INSTANCE_LEVEL_COUNT][8].
 * embreex's Embree is built with one instance level (its rtcore_ray.pxd: instID[1]), so Embree's
 * struct is 7 + 1 + 1 rows of 8; the two arrays below give room for up to INSTANCE_LEVELS levels of
 * both, so that Embree never writes past the struct whatever its build. Only the fixed fields are read. */
#define INSTANCE_LEVELS 8

typedef struct {
    float Ng_x[WIDTH], Ng_y[WIDTH], Ng_z[WIDTH];
    float u[WIDTH], v[WIDTH];
    unsigned int primID[WIDTH], geomID[WIDTH];
    unsigned int instID[INSTANCE_LEVELS][WIDTH];
    unsigned int instPrimID[INSTANCE_LEVELS][WIDTH];
} __attribute__((aligned(32))) Hit8;

/* struct RTCRayHit8: the ray (12 rows of 8, 384 bytes, a multiple of 32) and then the hit. */
typedef struct {
    Ray8 ray;
    Hit8 hit;
} __attribute__((aligned(32))) RayHit8;

/* void rtcIntersect8(const int *valid, RTCScene scene, struct RTCRayHit8 *rayhit,
 *                    struct RTCIntersectArguments *args); args NULL takes Embree's defaults. */
typedef void (*Intersect8)(const int *valid, void *scene, RayHit8 *rayhit, void *args);

/* RTC_INVALID_GEOMETRY_ID: the geomID, primID and instID embreex sets before each query. */
#define INVALID_ID 0xFFFFFFFFu

/* The first hit of each ray from origins[i] along directions[i], as embreex's
 * EmbreeScene.run(query='INTERSECT', output=True) answers it with rtcIntersect1.
 *
 * intersect8 : the address of Embree's rtcIntersect8; scene : a committed RTCScene.
 * origins, directions : as for shprt_occluded8 (a direction stride of 0: one direction for all).
 * primitive : (n,) int32, written: the triangle's primID, -1 where the ray hit nothing.
 * u, v : (n,) float32, written: Embree's barycentric u, v of the hit; 0 on a miss.
 * normal : (n, 3) float32, written: Embree's geometric normal Ng (x, y, z); 0 on a miss.
 * Each packet's rays and hits are set up as embreex sets up its one ray: tnear 0, tfar 1e37,
 * mask all ones, time, id and flags 0, geomID, primID and every instID RTC_INVALID_GEOMETRY_ID. */
void shprt_intersect8(void *intersect8, void *scene,
                      const char *origins, long origin_stride,
                      const char *directions, long direction_stride,
                      long n, int32_t *primitive, float *u, float *v, float *normal)
{
    Intersect8 trace = (Intersect8)intersect8;
    RayHit8 rayhit;
    int valid[WIDTH] __attribute__((aligned(32)));
    for (long base = 0; base < n; base += WIDTH) {
        long used = fill_packet(&rayhit.ray, valid, origins, origin_stride, directions, direction_stride, base, n);
        for (int k = 0; k < WIDTH; k++) {
            Hit8 *hit = &rayhit.hit;
            hit->Ng_x[k] = hit->Ng_y[k] = hit->Ng_z[k] = hit->u[k] = hit->v[k] = 0.0f;
            hit->primID[k] = hit->geomID[k] = INVALID_ID;
            for (int level = 0; level < INSTANCE_LEVELS; level++)
                hit->instID[level][k] = hit->instPrimID[level][k] = INVALID_ID;
        }
        trace(valid, scene, &rayhit, 0);
        for (long k = 0; k < used; k++) {
            long i = base + k;
            const Hit8 *hit = &rayhit.hit;
            int missed = hit->primID[k] == INVALID_ID;
            primitive[i] = missed ? -1 : (int32_t)hit->primID[k];
            u[i] = missed ? 0.0f : hit->u[k];
            v[i] = missed ? 0.0f : hit->v[k];
            normal[3 * i] = missed ? 0.0f : hit->Ng_x[k];
            normal[3 * i + 1] = missed ? 0.0f : hit->Ng_y[k];
            normal[3 * i + 2] = missed ? 0.0f : hit->Ng_z[k];
        }
    }
}
