//! The free-floating VGT structural model (MODEL.md).
