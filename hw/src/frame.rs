//! Frame conversion: packed formats to luma, and area resizing (`no_std`).
