// Shared by the SSR shaders (runtime/passes/ssr/, docs/ssr.md).
const float BACKGROUND_DEPTH = 1e30;  // Hi-Z value of background pixels and padding (never hit)
