/* Antialiased shapes laid onto a picture in plain C: the renderer's inner loop.
 *
 * A picture is three planes of floats (red, green, blue, each row after row, values 0 to 255).
 * A shape covers a pixel by its share, from the distance d of the pixel's centre to the shape's
 * edge: clamp(0.5 - d, 0, 1) (d negative inside), and is laid over what is there by that share:
 * value += (colour - value) * share. Pixel (i, j) spans [i, i + 1) x [j, j + 1).
 *
 * No Python, no allocation: the caller owns the picture. Each function returns 1 and the box it
 * may have changed, or 0 when the shape misses the picture (or a number given is not finite).
 */
#ifndef PENPUPPET_RASTER_H
#define PENPUPPET_RASTER_H

typedef struct {
    float *planes; /* 3 x height x width */
    int width, height;
} raster_picture;

typedef struct {
    int left, top, right, bottom; /* pixels, right and bottom not in it */
} raster_box;

/* A line from (px, py) to (qx, qy), r either side of it, with round ends. */
int raster_capsule(raster_picture *pic, double px, double py, double qx, double qy, double r,
                   const float colour[3], raster_box *box);

/* A disc of radius r at (x, y): a ring `ring` wide of `outline`, the rest `fill`. */
int raster_disc(raster_picture *pic, double x, double y, double r, double ring,
                const float outline[3], const float fill[3], raster_box *box);

/* The outline, w wide inwards, of the square with sides r from its centre (x, y). */
int raster_square(raster_picture *pic, double x, double y, double r, double w,
                  const float colour[3], raster_box *box);

#endif
