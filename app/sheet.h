// Contact sheets: tiles of rendered images with text labels under each, drawn with a built-in
// 5 x 7 bitmap font (no font files, so the sheet is the same on every machine).
#pragma once

#include <string>
#include <vector>

#include "core/image.h"

namespace hvr::app {

struct Tile {
  Image image;                       // associated RGBA; shown over black, opaque
  std::vector<std::string> lines;    // label lines under the image (ASCII; lower case shown as upper)
};

// Tiles laid out `columns` per row, each the size of the largest image, labels below.
Image contact_sheet(const std::vector<Tile>& tiles, int columns);

// Draws `text` with its top-left corner at (x, y), `scale` pixels per font pixel, clipped.
void draw_text(Image& image, int x, int y, const std::string& text, const glm::vec4& color, int scale = 1);

// Box-filtered downsample by an integer factor.
Image downsample(const Image& in, int factor);

}  // namespace hvr::app
