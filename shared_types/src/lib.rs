//! The IPC contract between the VGT processes (filled in by the IPC issue).
#![no_std]
