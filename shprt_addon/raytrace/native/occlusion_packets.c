/* Shadow rays through Embree's rtcOccluded8, eight at a time (raytrace/packet_occlusion.py loads it).
 *
 * embreex traces occlusion one ray at a time (rtcOccluded1 in a Cython loop). The bake's rays of
 * one point are consecutive and share their origin, so eight consecutive rays make a coherent
 * packet, and Embree's 8-wide packet traversal answers them in less time than eight single rays;
 * the answers are the same bit for bit (tests/core/test_packet_occlusion.py).
 *
 * No Embree header is needed: Python hands over the address of rtcOccluded8 (from the libembree4
 * embreex loads) and the RTCScene pointer (read from embreex's EmbreeScene with the layout checks
 * of raytrace/embree_buffers.py). The struct below mirrors struct RTCRay8 of Embree 4's
 * embree4/rtcore_ray.h: structure of arrays, 32-byte aligned, fields in this order.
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
        long used = n - base < WIDTH ? n - base : WIDTH;
        for (int k = 0; k < WIDTH; k++) {
            long i = base + (k < used ? k : 0);
            const float *o = (const float *)(origins + i * origin_stride);
            const float *d = (const float *)(directions + i * direction_stride);
            valid[k] = k < used ? -1 : 0;
            ray.org_x[k] = o[0]; ray.org_y[k] = o[1]; ray.org_z[k] = o[2]; ray.tnear[k] = TNEAR;
            ray.dir_x[k] = d[0]; ray.dir_y[k] = d[1]; ray.dir_z[k] = d[2]; ray.time[k] = 0.0f;
            ray.tfar[k] = TFAR; ray.mask[k] = MASK; ray.id[k] = 0; ray.flags[k] = 0;
        }
        trace(valid, scene, &ray, 0);
        for (long k = 0; k < used; k++)
            blocked[base + k] = ray.tfar[k] < 0.0f;
    }
}
