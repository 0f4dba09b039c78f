/* Antialiased shapes laid onto a picture: see raster.h. */
#include "raster.h" // raster_picture, raster_box, the shapes

#include <math.h> // floor, ceil, sqrt, fabs, fmin, fmax, isfinite

/* ---- the pixels a shape can touch ---------------------------------------------------------- */

/* The box of pixels within [x0, x1] x [y0, y1] and one more around, on the picture: 0 if none. */
static int
reach(const raster_picture *pic, double x0, double y0, double x1, double y1, raster_box *box)
{
    if (!isfinite(x0) || !isfinite(y0) || !isfinite(x1) || !isfinite(y1)) return 0;
    if (x1 < -1.0 || y1 < -1.0 || x0 > pic->width + 1.0 || y0 > pic->height + 1.0) return 0;
    double left = floor(x0) - 1, top = floor(y0) - 1, right = ceil(x1) + 1, bottom = ceil(y1) + 1;
    box->left = left < 0 ? 0 : (int)left;
    box->top = top < 0 ? 0 : (int)top;
    box->right = right > pic->width ? pic->width : (int)right;
    box->bottom = bottom > pic->height ? pic->height : (int)bottom;
    return box->left < box->right && box->top < box->bottom;
}

static float
share(double inside)
{
    double s = inside + 0.5;
    return s <= 0.0 ? 0.0f : s >= 1.0 ? 1.0f : (float)s;
}

/* share(r - sqrt(d2)) for a squared distance d2, with no root where the pixel is wholly in or
 * out (most of a shape's box) */
static float
share_at(double r, double d2)
{
    const double out = r + 0.5, in = r - 0.5;
    if (d2 >= out * out) return 0.0f;
    if (in > 0.0 && d2 <= in * in) return 1.0f;
    return share(r - sqrt(d2));
}

static void
lay(const raster_picture *pic, int x, int y, float cover, const float colour[3])
{
    const long plane = (long)pic->width * pic->height, at = (long)y * pic->width + x;
    for (int c = 0; c < 3; c++) {
        float *v = &pic->planes[c * plane + at];
        *v += (colour[c] - *v) * cover;
    }
}

/* ---- shapes -------------------------------------------------------------------------------- */

int
raster_capsule(raster_picture *pic, double px, double py, double qx, double qy, double r,
               const float colour[3], raster_box *box)
{
    if (!isfinite(r) || r < 0) return 0;
    if (!reach(pic, fmin(px, qx) - r, fmin(py, qy) - r, fmax(px, qx) + r, fmax(py, qy) + r, box))
        return 0;
    const double ux = qx - px, uy = qy - py, length2 = ux * ux + uy * uy;
    if (!isfinite(length2)) return 0;
    for (int y = box->top; y < box->bottom; y++) {
        const double dy = y + 0.5 - py;
        for (int x = box->left; x < box->right; x++) {
            const double dx = x + 0.5 - px;
            double t = length2 > 1e-12 ? (dx * ux + dy * uy) / length2 : 0.0;
            t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t; /* the segment's nearest point */
            const double ex = dx - t * ux, ey = dy - t * uy;
            const float cover = share_at(r, ex * ex + ey * ey);
            if (cover > 0.0f) lay(pic, x, y, cover, colour);
        }
    }
    return 1;
}

int
raster_disc(raster_picture *pic, double x, double y, double r, double ring,
            const float outline[3], const float fill[3], raster_box *box)
{
    if (!isfinite(r) || !isfinite(ring) || r < 0) return 0;
    if (ring < 0) ring = 0;
    if (!reach(pic, x - r, y - r, x + r, y + r, box)) return 0;
    for (int j = box->top; j < box->bottom; j++) {
        const double dy = j + 0.5 - y;
        for (int i = box->left; i < box->right; i++) {
            const double dx = i + 0.5 - x, d2 = dx * dx + dy * dy;
            const float outer = share_at(r, d2);
            if (outer <= 0.0f) continue; /* and so the fill within it */
            lay(pic, i, j, outer, outline);
            const float inner = share_at(r - ring, d2);
            if (inner > 0.0f) lay(pic, i, j, inner, fill);
        }
    }
    return 1;
}

int
raster_square(raster_picture *pic, double x, double y, double r, double w, const float colour[3],
              raster_box *box)
{
    if (!isfinite(r) || !isfinite(w) || r < 0) return 0;
    if (!reach(pic, x - r, y - r, x + r, y + r, box)) return 0;
    for (int j = box->top; j < box->bottom; j++) {
        const double dy = fabs(j + 0.5 - y);
        for (int i = box->left; i < box->right; i++) {
            const double dx = fabs(i + 0.5 - x), dist = dx > dy ? dx : dy;
            const float cover = share(r - dist) - share(r - w - dist);
            if (cover > 0.0f) lay(pic, i, j, cover, colour);
        }
    }
    return 1;
}
