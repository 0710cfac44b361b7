// Embree on neumann's bench rays: reads the files `neumann bench --export DIR` writes
// (spheres, rays, and neumann's closest hits), builds an Embree scene of sphere points,
// and times rtcIntersect1 and rtcIntersect8 on one thread, in alternating rounds, medians.
// It also counts the rays on which Embree's closest sphere differs from neumann's.
//
// Build and run: benches/embree/run.sh (not part of the default build or of CI).

#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

struct Case {
    std::vector<float> spheres;  // x, y, z, r
    std::vector<float> rays;     // ox, oy, oz, dx, dy, dz, tmin, tmax
    std::vector<int32_t> prim;   // neumann's closest sphere (-1: none)
    std::vector<float> t;
};

static bool load(const char* path, Case& c) {
    std::ifstream f(path, std::ios::binary);
    char magic[8];
    uint32_t head[3];
    if (!f.read(magic, 8) || std::memcmp(magic, "NEUMANNR", 8) != 0 ||
        !f.read(reinterpret_cast<char*>(head), sizeof head) || head[0] != 1) {
        std::fprintf(stderr, "%s: not a version-1 neumann bench export\n", path);
        return false;
    }
    const size_t ns = head[1], nr = head[2];
    c.spheres.resize(4 * ns);
    c.rays.resize(8 * nr);
    c.prim.resize(nr);
    c.t.resize(nr);
    f.read(reinterpret_cast<char*>(c.spheres.data()), 4 * ns * sizeof(float));
    f.read(reinterpret_cast<char*>(c.rays.data()), 8 * nr * sizeof(float));
    for (size_t i = 0; i < nr && f; i++) {
        f.read(reinterpret_cast<char*>(&c.prim[i]), 4);
        f.read(reinterpret_cast<char*>(&c.t[i]), 4);
    }
    if (!f) {
        std::fprintf(stderr, "%s: truncated\n", path);
        return false;
    }
    return true;
}

static double now() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// One pass of rtcIntersect1 over all rays; the closest sphere of each into `out`.
static void pass1(RTCScene scene, const Case& c, std::vector<int32_t>& out) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    const size_t n = c.prim.size();
    for (size_t i = 0; i < n; i++) {
        const float* r = &c.rays[8 * i];
        RTCRayHit rh;
        rh.ray.org_x = r[0], rh.ray.org_y = r[1], rh.ray.org_z = r[2];
        rh.ray.dir_x = r[3], rh.ray.dir_y = r[4], rh.ray.dir_z = r[5];
        rh.ray.tnear = r[6], rh.ray.tfar = r[7];
        rh.ray.time = 0, rh.ray.mask = ~0u, rh.ray.id = 0, rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &ctx, &rh);
        out[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : int32_t(rh.hit.primID);
    }
}

// One pass of rtcIntersect8 over all rays, eight consecutive rays per packet.
static void pass8(RTCScene scene, const Case& c, std::vector<int32_t>& out) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    const size_t n = c.prim.size();
    for (size_t i = 0; i < n; i += 8) {
        alignas(32) RTCRayHit8 rh;
        alignas(32) int valid[8];
        for (int l = 0; l < 8; l++) {
            const size_t k = std::min(i + l, n - 1);
            const float* r = &c.rays[8 * k];
            valid[l] = i + l < n ? -1 : 0;
            rh.ray.org_x[l] = r[0], rh.ray.org_y[l] = r[1], rh.ray.org_z[l] = r[2];
            rh.ray.dir_x[l] = r[3], rh.ray.dir_y[l] = r[4], rh.ray.dir_z[l] = r[5];
            rh.ray.tnear[l] = r[6], rh.ray.tfar[l] = r[7];
            rh.ray.time[l] = 0, rh.ray.mask[l] = ~0u, rh.ray.id[l] = 0, rh.ray.flags[l] = 0;
            rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect8(valid, scene, &ctx, &rh);
        for (int l = 0; l < 8 && i + l < n; l++)
            out[i + l] = rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID ? -1 : int32_t(rh.hit.primID[l]);
    }
}

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s SECONDS FILE...\n", argv[0]);
        return 2;
    }
    const double budget = std::atof(argv[1]);
    RTCDevice dev = rtcNewDevice("threads=1");
    if (!dev) {
        std::fprintf(stderr, "rtcNewDevice failed\n");
        return 1;
    }
    std::printf("%-8s %10s %12s %12s %10s %10s\n", "spheres", "build ms", "Intersect1",
                "Intersect8", "differ", "of rays");
    for (int a = 2; a < argc; a++) {
        Case c;
        if (!load(argv[a], c)) return 2;
        const size_t ns = c.spheres.size() / 4, nr = c.prim.size();
        const double t0 = now();
        RTCScene scene = rtcNewScene(dev);
        rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_SPHERE_POINT);
        float* v = static_cast<float*>(rtcSetNewGeometryBuffer(
            g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), ns));
        std::memcpy(v, c.spheres.data(), c.spheres.size() * sizeof(float));
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(scene);
        const double build_ms = (now() - t0) * 1e3;

        std::vector<int32_t> hits1(nr), hits8(nr);
        pass1(scene, c, hits1);  // warm-up, and the answers compared
        pass8(scene, c, hits8);
        size_t differ = 0;
        for (size_t i = 0; i < nr; i++) differ += hits1[i] != c.prim[i] || hits8[i] != c.prim[i];

        std::vector<double> r1, r8;
        const double start = now();
        while (r1.size() < 3 || now() - start < budget) {
            double s = now();
            pass1(scene, c, hits1);
            r1.push_back(nr / (now() - s) / 1e6);
            s = now();
            pass8(scene, c, hits8);
            r8.push_back(nr / (now() - s) / 1e6);
        }
        auto median = [](std::vector<double>& x) {
            std::sort(x.begin(), x.end());
            return x[x.size() / 2];
        };
        std::printf("%-8zu %10.1f %12.2f %12.2f %10zu %10zu\n", ns, build_ms, median(r1),
                    median(r8), differ, nr);
        rtcReleaseScene(scene);
    }
    rtcReleaseDevice(dev);
    return 0;
}
