// The ODTL raster driver for GDAL: a thin shim over odetlap's C API
// (crates/odetlap-c/include/odetlap.h), built as the plugin gdal_ODTL.so by
// scripts/gdal-plugin.sh. The only C++ in the project.
//
// Reading: the file is opened once (odtl_reader_open); a block is the largest tile, and
// a block read solves only the tiles it reaches, through the reader's cache of decoded
// tiles. Georeferencing and CRS are read by GDAL's own GeoTIFF driver from the
// one-cell GeoTIFF that carries the file's tags (odtl_reader_georef_geotiff), so they
// are what GDAL reports for the source GeoTIFF. Writing: CreateCopy with MAX_ERROR,
// MAX_RMS, BYTES, METHOD, EFFORT and THREADS.

#include "gdal_pam.h"
#include "gdal_priv.h"
#include "cpl_string.h"
#include "cpl_vsi.h"
#include "ogr_spatialref.h"

#include "odetlap.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace {

const unsigned char MAGIC[8] = {0x89, 'O', 'D', 'T', 'L', '\r', '\n', 0x1a};

GDALDataType gdal_type(uint32_t sample_type) {
    switch (sample_type) {
    case ODTL_SAMPLE_TYPE_INT16: return GDT_Int16;
    case ODTL_SAMPLE_TYPE_UINT16: return GDT_UInt16;
    case ODTL_SAMPLE_TYPE_INT32: return GDT_Int32;
    case ODTL_SAMPLE_TYPE_FLOAT32: return GDT_Float32;
    default: return GDT_Float64;
    }
}

// The odetlap type a GDAL band of `t` is stored as (a wider one where odetlap has no
// type of its own: lossless), or 0 for a type it cannot hold.
uint32_t odtl_type(GDALDataType t) {
    switch (t) {
    case GDT_Byte: return ODTL_SAMPLE_TYPE_INT16;
    case GDT_Int16: return ODTL_SAMPLE_TYPE_INT16;
    case GDT_UInt16: return ODTL_SAMPLE_TYPE_UINT16;
    case GDT_Int32: return ODTL_SAMPLE_TYPE_INT32;
    case GDT_UInt32: return ODTL_SAMPLE_TYPE_FLOAT64;
    case GDT_Float32: return ODTL_SAMPLE_TYPE_FLOAT32;
    case GDT_Float64: return ODTL_SAMPLE_TYPE_FLOAT64;
    default: return 0;
    }
}

CPLErr fail(const char *what) {
    CPLError(CE_Failure, CPLE_AppDefined, "ODTL: %s: %s", what, odtl_last_error());
    return CE_Failure;
}

// Reads a block's `rows` x `cols` cells with `read(buffer, bytes)` (an odtl_reader_read*
// call) into `image`, a block of `block_cols` x `block_rows` cells of `size` bytes: in
// place when the block is whole in width, else into a buffer laid out at the block's
// stride (the rest of the block zeroed).
template <typename Read>
CPLErr read_block(Read read, int rows, int cols, int block_cols, int block_rows, int size,
                  void *image, const char *what) {
    if (cols == block_cols) {
        if (read(image, static_cast<size_t>(rows) * cols * size) != ODTL_STATUS_OK)
            return fail(what);
        return CE_None;
    }
    std::vector<uint8_t> part(static_cast<size_t>(rows) * cols * size);
    if (read(part.data(), part.size()) != ODTL_STATUS_OK)
        return fail(what);
    std::memset(image, 0, static_cast<size_t>(block_cols) * block_rows * size);
    for (int r = 0; r < rows; ++r)
        std::memcpy(static_cast<uint8_t *>(image) + static_cast<size_t>(r) * block_cols * size,
                    part.data() + static_cast<size_t>(r) * cols * size,
                    static_cast<size_t>(cols) * size);
    return CE_None;
}

class ODTLRasterBand;
class ODTLOverviewBand;

// One overview level of a file (odtl_reader_read_overview): a dataset of one band,
// owned by the file's dataset, reading through its reader.
class ODTLOverviewDataset final : public GDALDataset {
  public:
    ODTLOverviewDataset(const OdtlReader *reader, const OdtlInfo &info, unsigned level);
};

class ODTLOverviewBand final : public GDALRasterBand {
    const OdtlReader *reader;
    OdtlInfo info;
    unsigned level;

  public:
    ODTLOverviewBand(ODTLOverviewDataset *ds, const OdtlReader *reader, const OdtlInfo &info,
                     unsigned level);
    CPLErr IReadBlock(int block_x, int block_y, void *image) override;
    double GetNoDataValue(int *has) override;
};

class ODTLDataset final : public GDALPamDataset {
    friend class ODTLRasterBand;
    std::vector<std::unique_ptr<ODTLOverviewDataset>> overviews;

    OdtlReader *reader = nullptr;
    OdtlInfo info{};
    OGRSpatialReference srs;
    double transform[6] = {0, 1, 0, 0, 0, 1};
    bool has_transform = false;

    void ReadGeoreferencing();

  public:
    ODTLDataset() { srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER); }
    ~ODTLDataset() override;

    static int Identify(GDALOpenInfo *open_info);
    static GDALDataset *Open(GDALOpenInfo *open_info);
    static GDALDataset *CreateCopy(const char *filename, GDALDataset *source, int strict,
                                   char **options, GDALProgressFunc progress,
                                   void *progress_data);

    CPLErr GetGeoTransform(double *out) override;
    const OGRSpatialReference *GetSpatialRef() const override;
};

class ODTLRasterBand final : public GDALPamRasterBand {
  public:
    ODTLRasterBand(ODTLDataset *ds);
    CPLErr IReadBlock(int block_x, int block_y, void *image) override;
    double GetNoDataValue(int *has) override;
    int GetOverviewCount() override;
    GDALRasterBand *GetOverview(int i) override;
};

ODTLDataset::~ODTLDataset() {
    FlushCache(true);
    overviews.clear();
    odtl_reader_close(reader);
}

int ODTLDataset::Identify(GDALOpenInfo *open_info) {
    return open_info->nHeaderBytes >= 8 &&
           std::memcmp(open_info->pabyHeader, MAGIC, sizeof(MAGIC)) == 0;
}

// The geotransform, CRS and AREA_OR_POINT of the file as GDAL's GeoTIFF driver reads
// its georeferencing tags.
void ODTLDataset::ReadGeoreferencing() {
    uint8_t *tiff = nullptr;
    size_t len = 0;
    if (odtl_reader_georef_geotiff(reader, &tiff, &len) != ODTL_STATUS_OK || tiff == nullptr)
        return;
    const std::string name = CPLSPrintf("/vsimem/odtl_georef_%p.tif", this);
    VSILFILE *f = VSIFileFromMemBuffer(name.c_str(), tiff, len, FALSE);
    if (f != nullptr) {
        VSIFCloseL(f);
        CPLPushErrorHandler(CPLQuietErrorHandler);
        GDALDataset *carrier = GDALDataset::FromHandle(
            GDALOpenEx(name.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr));
        CPLPopErrorHandler();
        if (carrier != nullptr) {
            has_transform = carrier->GetGeoTransform(transform) == CE_None;
            if (const OGRSpatialReference *s = carrier->GetSpatialRef()) {
                srs = *s;
                srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
            }
            if (const char *aop = carrier->GetMetadataItem(GDALMD_AREA_OR_POINT))
                GDALDataset::SetMetadataItem(GDALMD_AREA_OR_POINT, aop);
            GDALClose(carrier);
        }
        VSIUnlink(name.c_str());
    }
    odtl_free(tiff, len);
    if (!has_transform && info.has_geotransform) {
        std::memcpy(transform, info.geotransform, sizeof(transform));
        has_transform = true;
    }
    if (srs.IsEmpty() && info.epsg != 0)
        srs.importFromEPSG(static_cast<int>(info.epsg));
}

GDALDataset *ODTLDataset::Open(GDALOpenInfo *open_info) {
    if (!Identify(open_info) || open_info->fpL == nullptr)
        return nullptr;
    if (open_info->eAccess == GA_Update) {
        CPLError(CE_Failure, CPLE_NotSupported,
                 "ODTL: files are written whole (CreateCopy), not updated in place");
        return nullptr;
    }
    // The whole file, once: the reader keeps what it needs, not these bytes.
    VSIFSeekL(open_info->fpL, 0, SEEK_END);
    const vsi_l_offset size = VSIFTellL(open_info->fpL);
    VSIFSeekL(open_info->fpL, 0, SEEK_SET);
    std::vector<uint8_t> bytes;
    try {
        bytes.resize(static_cast<size_t>(size));
    } catch (const std::bad_alloc &) {
        CPLError(CE_Failure, CPLE_OutOfMemory, "ODTL: %s is too large to read",
                 open_info->pszFilename);
        return nullptr;
    }
    if (VSIFReadL(bytes.data(), 1, bytes.size(), open_info->fpL) != bytes.size()) {
        CPLError(CE_Failure, CPLE_FileIO, "ODTL: cannot read %s", open_info->pszFilename);
        return nullptr;
    }
    // ODTL_MAX_CELLS raises (or lowers) the decoder's limit on the grid's cells.
    const uint64_t max_cells =
        std::strtoull(CPLGetConfigOption("ODTL_MAX_CELLS", "0"), nullptr, 10);
    auto ds = std::make_unique<ODTLDataset>();
    if (odtl_reader_open(bytes.data(), bytes.size(), max_cells, &ds->reader) != ODTL_STATUS_OK) {
        fail(open_info->pszFilename);
        return nullptr;
    }
    odtl_reader_info(ds->reader, &ds->info);
    if (ds->info.rows > static_cast<uint64_t>(std::numeric_limits<int>::max()) ||
        ds->info.cols > static_cast<uint64_t>(std::numeric_limits<int>::max())) {
        CPLError(CE_Failure, CPLE_NotSupported, "ODTL: %s: the grid is too large for GDAL",
                 open_info->pszFilename);
        return nullptr;
    }
    ds->nRasterYSize = static_cast<int>(ds->info.rows);
    ds->nRasterXSize = static_cast<int>(ds->info.cols);
    ds->ReadGeoreferencing();
    for (size_t k = 0, n = odtl_reader_metadata_count(ds->reader); k < n; ++k) {
        const char *key = nullptr;
        const char *value = nullptr;
        if (odtl_reader_metadata(ds->reader, k, &key, &value) == ODTL_STATUS_OK)
            ds->GDALDataset::SetMetadataItem(key, value);
    }
    ds->SetBand(1, new ODTLRasterBand(ds.get()));
    for (unsigned level = 1; level <= ds->info.overview_count; ++level)
        ds->overviews.emplace_back(new ODTLOverviewDataset(ds->reader, ds->info, level));
    ds->SetDescription(open_info->pszFilename);
    ds->TryLoadXML();
    ds->oOvManager.Initialize(ds.get(), open_info->pszFilename);
    return ds.release();
}

CPLErr ODTLDataset::GetGeoTransform(double *out) {
    std::memcpy(out, transform, sizeof(transform));
    return has_transform ? CE_None : CE_Failure;
}

const OGRSpatialReference *ODTLDataset::GetSpatialRef() const {
    return srs.IsEmpty() ? nullptr : &srs;
}

ODTLRasterBand::ODTLRasterBand(ODTLDataset *ds) {
    poDS = ds;
    nBand = 1;
    eDataType = gdal_type(ds->info.sample_type);
    nBlockYSize = static_cast<int>(std::min<uint64_t>(ds->info.block_rows, ds->info.rows));
    nBlockXSize = static_cast<int>(std::min<uint64_t>(ds->info.block_cols, ds->info.cols));
}

double ODTLRasterBand::GetNoDataValue(int *has) {
    const ODTLDataset *ds = static_cast<ODTLDataset *>(poDS);
    if (has != nullptr)
        *has = ds->info.has_nodata ? TRUE : FALSE;
    return ds->info.has_nodata ? ds->info.nodata : 0.0;
}

CPLErr ODTLRasterBand::IReadBlock(int block_x, int block_y, void *image) {
    const ODTLDataset *ds = static_cast<ODTLDataset *>(poDS);
    const int x0 = block_x * nBlockXSize;
    const int y0 = block_y * nBlockYSize;
    const int cols = std::min(nBlockXSize, nRasterXSize - x0);
    const int rows = std::min(nBlockYSize, nRasterYSize - y0);
    const int size = GDALGetDataTypeSizeBytes(eDataType);
    const double void_value = ds->info.has_nodata ? ds->info.nodata : std::nan("");
    return read_block(
        [&](void *buf, size_t bytes) {
            return odtl_reader_read(ds->reader, y0, x0, rows, cols, ds->info.sample_type,
                                    void_value, buf, bytes);
        },
        rows, cols, nBlockXSize, nBlockYSize, size, image, "reading a block");
}

int ODTLRasterBand::GetOverviewCount() {
    ODTLDataset *ds = static_cast<ODTLDataset *>(poDS);
    const int internal = static_cast<int>(ds->overviews.size());
    return internal > 0 ? internal : GDALPamRasterBand::GetOverviewCount();
}

GDALRasterBand *ODTLRasterBand::GetOverview(int i) {
    ODTLDataset *ds = static_cast<ODTLDataset *>(poDS);
    if (ds->overviews.empty())
        return GDALPamRasterBand::GetOverview(i);
    if (i < 0 || i >= static_cast<int>(ds->overviews.size()))
        return nullptr;
    return ds->overviews[i]->GetRasterBand(1);
}

ODTLOverviewDataset::ODTLOverviewDataset(const OdtlReader *reader, const OdtlInfo &info,
                                         unsigned level) {
    nRasterYSize = static_cast<int>((info.rows + (1ull << level) - 1) >> level);
    nRasterXSize = static_cast<int>((info.cols + (1ull << level) - 1) >> level);
    eAccess = GA_ReadOnly;
    SetBand(1, new ODTLOverviewBand(this, reader, info, level));
}

ODTLOverviewBand::ODTLOverviewBand(ODTLOverviewDataset *ds, const OdtlReader *reader_,
                                   const OdtlInfo &info_, unsigned level_)
    : reader(reader_), info(info_), level(level_) {
    poDS = ds;
    nBand = 1;
    nRasterXSize = ds->GetRasterXSize();
    nRasterYSize = ds->GetRasterYSize();
    eDataType = gdal_type(info.sample_type);
    nBlockXSize = std::min(256, nRasterXSize);
    nBlockYSize = std::min(256, nRasterYSize);
}

double ODTLOverviewBand::GetNoDataValue(int *has) {
    if (has != nullptr)
        *has = info.has_nodata ? TRUE : FALSE;
    return info.has_nodata ? info.nodata : 0.0;
}

CPLErr ODTLOverviewBand::IReadBlock(int block_x, int block_y, void *image) {
    const int x0 = block_x * nBlockXSize;
    const int y0 = block_y * nBlockYSize;
    const int cols = std::min(nBlockXSize, nRasterXSize - x0);
    const int rows = std::min(nBlockYSize, nRasterYSize - y0);
    const int size = GDALGetDataTypeSizeBytes(eDataType);
    const double void_value = info.has_nodata ? info.nodata : std::nan("");
    return read_block(
        [&](void *buf, size_t bytes) {
            return odtl_reader_read_overview(reader, level, y0, x0, rows, cols, info.sample_type,
                                             void_value, buf, bytes);
        },
        rows, cols, nBlockXSize, nBlockYSize, size, image, "reading an overview block");
}

// A one-cell GeoTIFF in memory with `source`'s geotransform, CRS and AREA_OR_POINT, as
// GDAL's GeoTIFF driver writes them: the georeferencing odtl_compress keeps.
std::vector<uint8_t> georef_geotiff(GDALDataset *source) {
    std::vector<uint8_t> out;
    double gt[6];
    const bool has_gt = source->GetGeoTransform(gt) == CE_None;
    const OGRSpatialReference *srs = source->GetSpatialRef();
    if (!has_gt && srs == nullptr)
        return out;
    GDALDriver *gtiff = GetGDALDriverManager()->GetDriverByName("GTiff");
    if (gtiff == nullptr)
        return out;
    const std::string name = CPLSPrintf("/vsimem/odtl_create_%p.tif", source);
    GDALDataset *carrier = gtiff->Create(name.c_str(), 1, 1, 1, GDT_Int16, nullptr);
    if (carrier == nullptr)
        return out;
    if (const char *aop = source->GetMetadataItem(GDALMD_AREA_OR_POINT))
        carrier->SetMetadataItem(GDALMD_AREA_OR_POINT, aop);
    if (has_gt)
        carrier->SetGeoTransform(gt);
    if (srs != nullptr)
        carrier->SetSpatialRef(srs);
    GDALClose(carrier);
    vsi_l_offset len = 0;
    GByte *data = VSIGetMemFileBuffer(name.c_str(), &len, FALSE);
    if (data != nullptr)
        out.assign(data, data + len);
    VSIUnlink(name.c_str());
    return out;
}

GDALDataset *ODTLDataset::CreateCopy(const char *filename, GDALDataset *source, int strict,
                                     char **options, GDALProgressFunc progress,
                                     void *progress_data) {
    if (source->GetRasterCount() == 0) {
        CPLError(CE_Failure, CPLE_NotSupported, "ODTL: the source has no band");
        return nullptr;
    }
    if (source->GetRasterCount() > 1) {
        CPLError(strict ? CE_Failure : CE_Warning, CPLE_NotSupported,
                 "ODTL stores one band: band 1 of %d is written", source->GetRasterCount());
        if (strict)
            return nullptr;
    }
    GDALRasterBand *band = source->GetRasterBand(1);
    const uint32_t type = odtl_type(band->GetRasterDataType());
    if (type == 0) {
        CPLError(CE_Failure, CPLE_NotSupported,
                 "ODTL stores Byte, Int16, UInt16, Int32, UInt32, Float32 and Float64 bands, not %s",
                 GDALGetDataTypeName(band->GetRasterDataType()));
        return nullptr;
    }
    const char *method = CSLFetchNameValueDef(options, "METHOD", "LATTICE");
    if (!EQUAL(method, "LATTICE")) {
        CPLError(CE_Failure, CPLE_IllegalArg,
                 "ODTL: METHOD=%s: format 1 holds the lattice method (LATTICE) alone", method);
        return nullptr;
    }
    OdtlCompressOptions opts = odtl_compress_options_default();
    if (const char *v = CSLFetchNameValue(options, "MAX_ERROR"))
        opts.max_error = CPLAtof(v);
    if (const char *v = CSLFetchNameValue(options, "MAX_RMS"))
        opts.max_rms = CPLAtof(v);
    if (const char *v = CSLFetchNameValue(options, "BYTES"))
        opts.bytes = std::strtoull(v, nullptr, 10);
    if (const char *v = CSLFetchNameValue(options, "EFFORT")) {
        char *end = nullptr;
        const long effort = std::strtol(v, &end, 10);
        if (end == v || *end != '\0' || effort < 1 || effort > 9) {
            CPLError(CE_Failure, CPLE_IllegalArg, "ODTL: EFFORT=%s: a level from 1 to 9", v);
            return nullptr;
        }
        opts.effort = static_cast<uint32_t>(effort);
    }
    const char *threads = CSLFetchNameValueDef(options, "THREADS", "ALL_CPUS");
    opts.threads = EQUAL(threads, "ALL_CPUS") ? 0 : static_cast<uint32_t>(atoi(threads));
    int has_nodata = FALSE;
    const double nodata = band->GetNoDataValue(&has_nodata);
    if (has_nodata) {
        opts.has_nodata = 1;
        opts.nodata = nodata;
    }
    const std::vector<uint8_t> georef = georef_geotiff(source);
    opts.georef_geotiff = georef.empty() ? nullptr : georef.data();
    opts.georef_geotiff_len = georef.size();

    const int cols = source->GetRasterXSize();
    const int rows = source->GetRasterYSize();
    const GDALDataType stored = gdal_type(type);
    const int size = GDALGetDataTypeSizeBytes(stored);
    std::vector<uint8_t> cells;
    try {
        cells.resize(static_cast<size_t>(rows) * cols * size);
    } catch (const std::bad_alloc &) {
        CPLError(CE_Failure, CPLE_OutOfMemory, "ODTL: a %dx%d grid does not fit in memory", cols, rows);
        return nullptr;
    }
    if (progress != nullptr && !progress(0.0, "reading", progress_data))
        return nullptr;
    if (band->RasterIO(GF_Read, 0, 0, cols, rows, cells.data(), cols, rows, stored, 0, 0,
                       nullptr) != CE_None)
        return nullptr;
    uint8_t *bytes = nullptr;
    size_t len = 0;
    if (odtl_compress(cells.data(), type, rows, cols, &opts, &bytes, &len) != ODTL_STATUS_OK) {
        fail(filename);
        return nullptr;
    }
    cells.clear();
    cells.shrink_to_fit();
    VSILFILE *f = VSIFOpenL(filename, "wb");
    const bool written = f != nullptr && VSIFWriteL(bytes, 1, len, f) == len;
    if (f != nullptr && VSIFCloseL(f) != 0) {
        odtl_free(bytes, len);
        CPLError(CE_Failure, CPLE_FileIO, "ODTL: cannot write %s", filename);
        return nullptr;
    }
    odtl_free(bytes, len);
    if (!written) {
        CPLError(CE_Failure, CPLE_FileIO, "ODTL: cannot write %s", filename);
        return nullptr;
    }
    if (progress != nullptr)
        progress(1.0, "", progress_data);
    GDALOpenInfo open_info(filename, GA_ReadOnly);
    return Open(&open_info);
}

} // namespace

extern "C" void GDALRegister_ODTL() {
    if (!GDAL_CHECK_VERSION("ODTL"))
        return;
    if (GDALGetDriverByName("ODTL") != nullptr)
        return;
    GDALDriver *driver = new GDALDriver();
    driver->SetDescription("ODTL");
    driver->SetMetadataItem(GDAL_DCAP_RASTER, "YES");
    driver->SetMetadataItem(GDAL_DMD_LONGNAME, "odetlap compressed terrain (.odtl)");
    driver->SetMetadataItem(GDAL_DMD_EXTENSION, "odtl");
    driver->SetMetadataItem(GDAL_DCAP_VIRTUALIO, "YES");
    driver->SetMetadataItem(GDAL_DMD_CREATIONDATATYPES,
                            "Byte Int16 UInt16 Int32 UInt32 Float32 Float64");
    driver->SetMetadataItem(
        GDAL_DMD_CREATIONOPTIONLIST,
        "<CreationOptionList>"
        "  <Option name='MAX_ERROR' type='float' description='Every valid cell within this "
        "of the original, in the grid units (default: 1% of the elevation range)'/>"
        "  <Option name='MAX_RMS' type='float' description='The smallest file whose RMS "
        "error is at most this'/>"
        "  <Option name='BYTES' type='int' description='The file at most this many bytes, "
        "its error as small as it can be'/>"
        "  <Option name='METHOD' type='string-select' default='LATTICE' description='The "
        "compression method'>"
        "    <Value>LATTICE</Value>"
        "  </Option>"
        "  <Option name='EFFORT' type='int' min='1' max='9' default='3' description='How hard "
        "the search tries: 1 (fastest) to 9 (smallest files); every level meets the bound'/>"
        "  <Option name='THREADS' type='string' default='ALL_CPUS' description='Threads to "
        "compress with: a number or ALL_CPUS (the file does not depend on it)'/>"
        "</CreationOptionList>");
    driver->SetMetadataItem("ODTL_VERSION", odtl_version());
    driver->pfnIdentify = ODTLDataset::Identify;
    driver->pfnOpen = ODTLDataset::Open;
    driver->pfnCreateCopy = ODTLDataset::CreateCopy;
    GetGDALDriverManager()->RegisterDriver(driver);
}
