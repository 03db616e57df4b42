/* A stand-in for the NVIDIA driver's libcuda.so.1, for the tests of the cuda backend's driver probe and plugin
 * loader (backend/cuda/probe.cpp, backend/plugin_loader.cpp) on machines without a GPU: put its folder first on LD_LIBRARY_PATH.
 * PIXOOD_FAKE_GPU says what it reports: "MAJOR.MINOR" (one GPU of that compute capability, default 9.0),
 * "none" (no device) or "init-error" (cuInit fails). Only the probe's entry points exist: the CUDA runtime finds
 * no driver in it, as with a driver too old for the toolkit. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char* mode(void) {
  const char* m = getenv("PIXOOD_FAKE_GPU");
  return m && *m ? m : "9.0";
}

int cuInit(unsigned flags) {
  (void)flags;
  return strcmp(mode(), "init-error") == 0 ? 100 /* CUDA_ERROR_NO_DEVICE */ : 0;
}

int cuGetErrorString(int error, const char** s) {
  *s = error == 100 ? "no CUDA-capable device is detected" : "unknown error";
  return 0;
}

int cuDeviceGetCount(int* n) {
  *n = strcmp(mode(), "none") == 0 ? 0 : 1;
  return 0;
}

int cuDeviceGet(int* dev, int ordinal) {
  *dev = ordinal;
  return ordinal == 0 ? 0 : 101 /* CUDA_ERROR_INVALID_DEVICE */;
}

int cuDeviceGetName(char* name, int len, int dev) {
  (void)dev;
  snprintf(name, (size_t)len, "Fake GPU");
  return 0;
}

int cuDeviceGetAttribute(int* value, int attribute, int dev) {
  int major = 9, minor = 0;
  (void)dev;
  if (sscanf(mode(), "%d.%d", &major, &minor) != 2) major = 9, minor = 0;
  if (attribute == 75) *value = major;
  else if (attribute == 76) *value = minor;
  else return 1 /* CUDA_ERROR_INVALID_VALUE */;
  return 0;
}

int cuDeviceTotalMem_v2(size_t* bytes, int dev) {
  (void)dev;
  *bytes = (size_t)80 << 30;
  return 0;
}
