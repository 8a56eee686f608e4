// NIfTI-1 single-file volumes (.nii, .nii.gz): niftiio parses the header, we check it and read
// the voxels ourselves so that every failure is a one-line InputError with sizes.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>

#include <nifti/nifti1_io.h>

#include "core/io/readers.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

struct HeaderDeleter {
  void operator()(nifti_1_header* header) const { std::free(header); }
};

std::optional<FileType> file_type_of_datatype(int datatype) {
  switch (datatype) {
    case DT_UINT8: return FileType::kUint8;
    case DT_UINT16: return FileType::kUint16;
    case DT_FLOAT32: return FileType::kFloat32;
    case DT_INT8: return FileType::kInt8;
    case DT_INT16: return FileType::kInt16;
    default: return std::nullopt;
  }
}

bool is_gzip_name(const fs::path& path) { return to_lower(path.filename().string()).ends_with(".gz"); }

}  // namespace

Volume read_nifti(const fs::path& path) {
  // niftiio reports problems on stderr and returns NULL; we say what is wrong ourselves.
  nifti_set_debug_level(0);
  nifti_set_allow_upper_fext(1);
  int swapped = 0;
  // check = 0: fields are validated below, with messages that say which one is wrong.
  std::unique_ptr<nifti_1_header, HeaderDeleter> owned(
      nifti_read_header(path.string().c_str(), &swapped, 0));
  if (!owned) fail(path, "not a NIfTI-1 file (no readable 348-byte header)");
  const nifti_1_header& h = *owned;

  const std::string_view magic(h.magic, strnlen(h.magic, sizeof h.magic));
  if (magic == "ni1") fail(path, "header is for a separate .hdr/.img pair, which is not supported");
  if (magic != "n+1") fail(path, "not a NIfTI-1 file (magic is not \"n+1\")");

  const int rank = h.dim[0];
  if (rank < 2 || rank > 4 || (rank == 4 && h.dim[4] != 1)) {
    if (rank == 4) fail(path, "dim[4] = ", h.dim[4], ": only one time point (3-D volumes) is supported");
    fail(path, "dim[0] = ", rank, ": only 2-D and 3-D volumes are supported");
  }

  const std::optional<FileType> type = file_type_of_datatype(h.datatype);
  if (!type) {
    std::string_view name = nifti_datatype_to_string(h.datatype);  // "NIFTI_TYPE_INT32", "DT_UNKNOWN"
    if (name.starts_with("NIFTI_TYPE_")) name.remove_prefix(11);
    if (name.starts_with("DT_")) name.remove_prefix(3);
    fail(path, "datatype ", to_lower(name), " (", h.datatype,
         ") is not supported (", kSupportedTypes, " are)");
  }

  if (!std::isfinite(h.vox_offset) || h.vox_offset < 348.0f || h.vox_offset != std::floor(h.vox_offset)) {
    fail(path, "vox_offset ", h.vox_offset, " is not a whole byte offset past the 348-byte header");
  }

  VolumeHeader header;
  header.type = *type;
  // A 2-D file (dim[0] = 2) is one slice; its dim[3] and pixdim[3] mean nothing, and 1 is the
  // neutral extent and spacing.
  header.dims = {h.dim[1], h.dim[2], rank >= 3 ? h.dim[3] : 1};
  // pixdim is in xyzt_units (usually mm); the renderer's world unit is whatever the file's is.
  header.spacing = glm::dvec3(h.pixdim[1], h.pixdim[2], rank >= 3 ? h.pixdim[3] : 1.0f);
  if (h.qform_code > 0) header.origin = glm::dvec3(h.qoffset_x, h.qoffset_y, h.qoffset_z);

  const bool scaled = h.scl_slope != 0.0f && !(h.scl_slope == 1.0f && h.scl_inter == 0.0f);
  if (scaled && (!std::isfinite(h.scl_slope) || !std::isfinite(h.scl_inter))) {
    fail(path, "scl_slope ", h.scl_slope, " / scl_inter ", h.scl_inter, " are not finite");
  }

  DataLayout layout;
  layout.file = path;
  // The header was byte-swapped to be readable, so the voxels are in the other byte order.
  layout.endian = swapped != 0 ? (native_endian() == Endian::kLittle ? Endian::kBig : Endian::kLittle)
                               : native_endian();
  // vox_offset is a float: it must be a whole number of bytes past the 348-byte header (a NaN, a
  // negative or a huge value is not an offset; casting it would be undefined).
  if (!(h.vox_offset >= 0.0f && h.vox_offset <= 1e15f) || h.vox_offset != std::floor(h.vox_offset))
    fail(path, "vox_offset ", h.vox_offset, " is not a byte offset");
  const auto vox_offset = static_cast<std::uint64_t>(h.vox_offset);
  if (is_gzip_name(path)) {
    layout.gzip = true;
    layout.decoded_offset = vox_offset;
  } else {
    layout.offset = vox_offset;
  }
  Volume volume = read_voxels(path, header, layout);
  if (!scaled) return volume;

  // scl_slope / scl_inter map stored values to real ones (NIfTI-1 §"scl_slope"), so a scaled
  // file of any stored type becomes float32 real values: the data means the scaled numbers.
  const double slope = h.scl_slope, inter = h.scl_inter;
  if (volume.type() == ScalarType::kFloat32) {
    for (float& v : volume.values<float>()) v = static_cast<float>(v * slope + inter);
    return volume;
  }
  Volume real(volume.dims(), ScalarType::kFloat32, volume.spacing(), volume.origin(), path.string());
  std::vector<float>& out = real.values<float>();
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = static_cast<float>(volume.value(i) * slope + inter);
  }
  return real;
}

}  // namespace hvr::io::detail
