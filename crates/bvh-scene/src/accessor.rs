//! Bounds-checked reading of glTF accessors (the `gltf` crate's reader trusts
//! the file's sizes and can panic or debug-assert on bad ones).
//!
//! Handles every component type, normalized integers (glTF 2.0 §3.11
//! "Animations"/"Meshes": `f = max(c / (2ⁿ⁻¹ − 1), −1)` for signed,
//! `f = c / (2ⁿ − 1)` for unsigned), byte strides, and sparse accessors.

use gltf::accessor::{DataType, Dimensions};

/// What went wrong reading one accessor; the caller adds file, mesh and primitive.
#[derive(Debug)]
pub(crate) struct AccessorFault {
    pub accessor: usize,
    pub message: String,
}

fn fault(accessor: usize, message: impl Into<String>) -> AccessorFault {
    AccessorFault {
        accessor,
        message: message.into(),
    }
}

fn component_size(data_type: DataType) -> usize {
    match data_type {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn component_count(dimensions: Dimensions) -> usize {
    match dimensions {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

/// One component at `bytes[0..size]`, as f32.
fn read_component(bytes: &[u8], data_type: DataType, normalized: bool) -> f32 {
    let b = |i: usize| bytes.get(i).copied().unwrap_or(0);
    match data_type {
        DataType::F32 => f32::from_le_bytes([b(0), b(1), b(2), b(3)]),
        DataType::U32 => u32::from_le_bytes([b(0), b(1), b(2), b(3)]) as f32,
        DataType::I8 => {
            let c = b(0) as i8 as f32;
            if normalized { (c / 127.0).max(-1.0) } else { c }
        }
        DataType::U8 => {
            let c = b(0) as f32;
            if normalized { c / 255.0 } else { c }
        }
        DataType::I16 => {
            let c = i16::from_le_bytes([b(0), b(1)]) as f32;
            if normalized {
                (c / 32767.0).max(-1.0)
            } else {
                c
            }
        }
        DataType::U16 => {
            let c = u16::from_le_bytes([b(0), b(1)]) as f32;
            if normalized { c / 65535.0 } else { c }
        }
    }
}

fn read_index(bytes: &[u8], data_type: DataType) -> Option<u32> {
    match data_type {
        DataType::U8 => bytes.first().map(|&x| x as u32),
        DataType::U16 => Some(u16::from_le_bytes([*bytes.first()?, *bytes.get(1)?]) as u32),
        DataType::U32 => Some(u32::from_le_bytes([
            *bytes.first()?,
            *bytes.get(1)?,
            *bytes.get(2)?,
            *bytes.get(3)?,
        ])),
        _ => None,
    }
}

/// The bytes of a buffer view, checked against the loaded buffer.
fn view_bytes<'b>(
    view: &gltf::buffer::View<'_>,
    buffers: &'b [gltf::buffer::Data],
    accessor: usize,
) -> Result<&'b [u8], AccessorFault> {
    let buffer = buffers.get(view.buffer().index()).ok_or_else(|| {
        fault(
            accessor,
            format!("buffer {} missing", view.buffer().index()),
        )
    })?;
    let start = view.offset();
    let end = start.checked_add(view.length());
    end.and_then(|end| buffer.0.get(start..end)).ok_or_else(|| {
        fault(
            accessor,
            format!(
                "bufferView {} (offset {}, length {}) is out of range of buffer {} ({} bytes)",
                view.index(),
                start,
                view.length(),
                view.buffer().index(),
                buffer.0.len()
            ),
        )
    })
}

/// Element `i` of a strided run inside `bytes`: `bytes[offset + i·stride ..][..element]`.
struct Strided<'b> {
    bytes: &'b [u8],
    offset: usize,
    stride: usize,
}

impl Strided<'_> {
    fn element(&self, i: usize, size: usize) -> &[u8] {
        let start = self.offset + i * self.stride;
        &self.bytes[start..start + size]
    }
}

/// Checks that `count` elements of `size` bytes fit in `bytes` from `offset` with `stride`.
fn strided<'b>(
    bytes: &'b [u8],
    offset: usize,
    stride: usize,
    count: usize,
    size: usize,
    accessor: usize,
    what: &str,
) -> Result<Strided<'b>, AccessorFault> {
    if count == 0 {
        return Ok(Strided {
            bytes,
            offset: 0,
            stride,
        });
    }
    let end = (count - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(offset))
        .and_then(|x| x.checked_add(size));
    match end {
        Some(end) if end <= bytes.len() => Ok(Strided {
            bytes,
            offset,
            stride,
        }),
        _ => Err(fault(
            accessor,
            format!(
                "{what}: {count} elements of {size} bytes (offset {offset}, stride {stride}) \
                 overrun the buffer view ({} bytes)",
                bytes.len()
            ),
        )),
    }
}

/// Reads an accessor as `count × N` floats (normalized integers mapped to [0,1]/[−1,1],
/// other integers converted), sparse substitution applied. `N` must match its type.
pub(crate) fn read_floats<const N: usize>(
    accessor: &gltf::Accessor<'_>,
    buffers: &[gltf::buffer::Data],
) -> Result<Vec<[f32; N]>, AccessorFault> {
    let index = accessor.index();
    let n = component_count(accessor.dimensions());
    if n != N || matches!(accessor.dimensions(), Dimensions::Mat2 | Dimensions::Mat3) {
        return Err(fault(
            index,
            format!("expected {N} components, found {:?}", accessor.dimensions()),
        ));
    }
    let data_type = accessor.data_type();
    let normalized = accessor.normalized();
    let csize = component_size(data_type);
    let esize = csize * N;
    let count = accessor.count();
    let mut out = vec![[0.0f32; N]; count];

    let decode = |e: &[u8]| {
        let mut v = [0.0f32; N];
        for (c, slot) in v.iter_mut().enumerate() {
            *slot = read_component(&e[c * csize..], data_type, normalized);
        }
        v
    };

    if let Some(view) = accessor.view() {
        let bytes = view_bytes(&view, buffers, index)?;
        let stride = view.stride().unwrap_or(esize).max(esize);
        let run = strided(
            bytes,
            accessor.offset(),
            stride,
            count,
            esize,
            index,
            "data",
        )?;
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = decode(run.element(i, esize));
        }
    }

    if let Some(sparse) = accessor.sparse() {
        let scount = sparse.count();
        let iv = sparse.indices();
        let itype = match iv.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let isize = component_size(itype);
        let ibytes = view_bytes(&iv.view(), buffers, index)?;
        let iview = strided(
            ibytes,
            iv.offset(),
            isize,
            scount,
            isize,
            index,
            "sparse indices",
        )?;
        let vv = sparse.values();
        let vbytes = view_bytes(&vv.view(), buffers, index)?;
        let vview = strided(
            vbytes,
            vv.offset(),
            esize,
            scount,
            esize,
            index,
            "sparse values",
        )?;
        for k in 0..scount {
            let target = read_index(iview.element(k, isize), itype)
                .ok_or_else(|| fault(index, "bad sparse index"))? as usize;
            let slot = out.get_mut(target).ok_or_else(|| {
                fault(
                    index,
                    format!("sparse index {target} out of range (count {count})"),
                )
            })?;
            *slot = decode(vview.element(k, esize));
        }
    }
    Ok(out)
}

/// Reads an index accessor (u8/u16/u32 scalars), checking each index against `vertex_count`.
pub(crate) fn read_indices(
    accessor: &gltf::Accessor<'_>,
    buffers: &[gltf::buffer::Data],
    vertex_count: usize,
) -> Result<Vec<u32>, AccessorFault> {
    let index = accessor.index();
    let data_type = accessor.data_type();
    if !matches!(data_type, DataType::U8 | DataType::U16 | DataType::U32)
        || accessor.dimensions() != Dimensions::Scalar
    {
        return Err(fault(
            index,
            format!(
                "indices must be unsigned scalars, found {:?} {:?}",
                data_type,
                accessor.dimensions()
            ),
        ));
    }
    // Integers up to 2³² are read through f32 exactly only below 2²⁴, so indices
    // are read as integers here, not through `read_floats`.
    let size = component_size(data_type);
    let count = accessor.count();
    let mut out = vec![0u32; count];
    if let Some(view) = accessor.view() {
        let bytes = view_bytes(&view, buffers, index)?;
        let stride = view.stride().unwrap_or(size).max(size);
        let run = strided(
            bytes,
            accessor.offset(),
            stride,
            count,
            size,
            index,
            "indices",
        )?;
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = read_index(run.element(i, size), data_type)
                .ok_or_else(|| fault(index, "bad index"))?;
        }
    }
    if let Some(sparse) = accessor.sparse() {
        let scount = sparse.count();
        let iv = sparse.indices();
        let itype = match iv.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let isize = component_size(itype);
        let iview = strided(
            view_bytes(&iv.view(), buffers, index)?,
            iv.offset(),
            isize,
            scount,
            isize,
            index,
            "sparse indices",
        )?;
        let vv = sparse.values();
        let vview = strided(
            view_bytes(&vv.view(), buffers, index)?,
            vv.offset(),
            size,
            scount,
            size,
            index,
            "sparse values",
        )?;
        for k in 0..scount {
            let target = read_index(iview.element(k, isize), itype)
                .ok_or_else(|| fault(index, "bad sparse index"))? as usize;
            let value = read_index(vview.element(k, size), data_type)
                .ok_or_else(|| fault(index, "bad sparse value"))?;
            let slot = out
                .get_mut(target)
                .ok_or_else(|| fault(index, format!("sparse index {target} out of range")))?;
            *slot = value;
        }
    }
    if let Some((i, &bad)) = out
        .iter()
        .enumerate()
        .find(|&(_, &v)| v as usize >= vertex_count)
    {
        return Err(fault(
            index,
            format!("index {i} is {bad}, out of range of {vertex_count} vertices"),
        ));
    }
    Ok(out)
}
