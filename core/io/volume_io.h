// Volume and image files. Third-party I/O libraries (niftiio, OpenImageIO, zlib) stay behind
// this header. Every reader throws InputError with one line naming the file and the problem.
#pragma once

#include <filesystem>
#include <string>

#include "core/image.h"
#include "core/volume.h"

namespace hvr::io {

// By extension: .nii / .nii.gz (NIfTI-1), .nrrd / .nhdr (NRRD, raw or gzip encoding, attached
// or detached data), .raw (with the sidecar <file>.json: {"dims": [x, y, z], "type": "uint8" |
// "uint16" | "float32" | "int8" | "int16", "spacing": [..], "origin": [..], "endian": "little" |
// "big"}), .vtk (legacy STRUCTURED_POINTS, ASCII or BINARY).
// Stored types: uint8, uint16, float32 as they are; int8 and int16 are widened to float32
// (exact); every other type is rejected.
Volume read_volume(const std::filesystem::path& path);

// .nrrd (gzip encoding, attached) or .raw (plus its .json sidecar). Written to a temporary name
// and renamed, so a file is complete or absent.
void write_volume(const Volume& volume, const std::filesystem::path& path);

// Images through OpenImageIO. .png: 8-bit straight alpha; .tif/.tiff: 16-bit straight alpha;
// .exr: float, associated alpha (the EXR convention). Written to a temporary name, then renamed.
void write_image(const Image& image, const std::filesystem::path& path);
// Returns associated (premultiplied) linear RGBA whatever the file's alpha convention.
Image read_image(const std::filesystem::path& path);

// Writes `text` to `path` through a temporary file and a rename.
void write_text_atomic(const std::filesystem::path& path, const std::string& text);

// On SIGINT, SIGTERM or SIGHUP, removes the temporary files being written, then dies of the
// signal as it would have: an interrupted run leaves neither a partial file under its final name
// nor a temporary one beside it. The command line installs it first thing.
void remove_partial_files_on_signals();

}  // namespace hvr::io
