//! MP4 (H.264) to RGB frames.

use super::{Video, resize_bilinear, video_error};
use crate::EnvError;
use openh264::OpenH264API;
use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig, Flush};
use openh264::formats::YUVSource;
use std::io::BufReader;
use std::path::Path;

const START_CODE: [u8; 4] = [0, 0, 0, 1];

pub(super) fn read(path: &Path, resize: Option<(usize, usize)>) -> Result<Video, EnvError> {
    let err = |e: &dyn std::fmt::Display| video_error(path, e);
    let file = std::fs::File::open(path).map_err(|e| err(&e))?;
    let size = file.metadata().map_err(|e| err(&e))?.len();
    let mut mp4 = mp4::Mp4Reader::read_header(BufReader::new(file), size)
        .map_err(|e| err(&format!("not a readable MP4 file: {e}")))?;
    let track = mp4
        .tracks()
        .values()
        .find(|t| matches!(t.media_type(), Ok(mp4::MediaType::H264)))
        .ok_or_else(|| err(&"the file has no H.264 video track"))?;
    let track_id = track.track_id();
    let samples = track.sample_count();
    let avcc = &track
        .trak
        .mdia
        .minf
        .stbl
        .stsd
        .avc1
        .as_ref()
        .ok_or_else(|| err(&"the H.264 track has no avc1 sample description"))?
        .avcc;
    let length_size = (avcc.length_size_minus_one & 3) as usize + 1;
    // MP4 keeps the parameter sets in the track header and length-prefixes the NAL units;
    // OpenH264 reads an Annex B stream, so the first packet carries the parameter sets.
    let mut parameter_sets = Vec::new();
    for nal in avcc
        .sequence_parameter_sets
        .iter()
        .chain(&avcc.picture_parameter_sets)
    {
        parameter_sets.extend_from_slice(&START_CODE);
        parameter_sets.extend_from_slice(&nal.bytes);
    }
    let config = DecoderConfig::new().flush_after_decode(Flush::NoFlush);
    let mut decoder = Decoder::with_api_config(OpenH264API::from_source(), config)
        .map_err(|e| err(&format!("cannot start the H.264 decoder: {e}")))?;
    let mut video = Video {
        width: 0,
        height: 0,
        frames: Vec::new(),
    };
    let mut packet = parameter_sets;
    for i in 1..=samples {
        let Some(sample) = mp4
            .read_sample(track_id, i)
            .map_err(|e| err(&format!("sample {i}: {e}")))?
        else {
            continue;
        };
        annex_b(&sample.bytes, length_size, &mut packet)
            .map_err(|reason| err(&format!("sample {i}: {reason}")))?;
        let decoded = decoder
            .decode(&packet)
            .map_err(|e| err(&format!("sample {i} does not decode: {e}")))?;
        if let Some(image) = decoded {
            push_frame(&mut video, &image, resize, path)?;
        }
        packet.clear();
    }
    let rest = decoder
        .flush_remaining()
        .map_err(|e| err(&format!("flushing the decoder: {e}")))?;
    for image in &rest {
        push_frame(&mut video, image, resize, path)?;
    }
    if video.frames.is_empty() {
        return Err(err(&"the H.264 track decoded to no frames"));
    }
    Ok(video)
}

/// Appends the NAL units of one length-prefixed MP4 sample to `out` with start codes.
fn annex_b(sample: &[u8], length_size: usize, out: &mut Vec<u8>) -> Result<(), String> {
    let mut rest = sample;
    while !rest.is_empty() {
        if rest.len() < length_size {
            return Err("a NAL unit length is cut short".into());
        }
        let len = rest[..length_size]
            .iter()
            .fold(0usize, |acc, &b| (acc << 8) | b as usize);
        rest = &rest[length_size..];
        if len > rest.len() {
            return Err(format!(
                "a NAL unit claims {len} bytes, {} remain",
                rest.len()
            ));
        }
        out.extend_from_slice(&START_CODE);
        out.extend_from_slice(&rest[..len]);
        rest = &rest[len..];
    }
    Ok(())
}

/// Appends one decoded frame as RGB, resized to `size` (height, width) when given.
fn push_frame(
    video: &mut Video,
    image: &DecodedYUV<'_>,
    size: Option<(usize, usize)>,
    path: &Path,
) -> Result<(), EnvError> {
    let (width, height) = image.dimensions();
    let (out_h, out_w) = size.unwrap_or((height, width));
    if video.frames.is_empty() {
        video.width = out_w;
        video.height = out_h;
    }
    if (out_w, out_h) != (video.width, video.height) {
        return Err(video_error(
            path,
            format!(
                "frame {} is {width}x{height}, the first was {}x{}",
                video.frames.len(),
                video.width,
                video.height
            ),
        ));
    }
    let mut rgb = vec![0u8; width * height * 3];
    image.write_rgb8(&mut rgb);
    if (out_h, out_w) != (height, width) {
        rgb = resize_bilinear(&rgb, height, width, out_h, out_w);
    }
    video.frames.push(rgb);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_prefixed_units_become_start_coded() {
        let sample = [0, 0, 0, 2, 0x65, 0xAA, 0, 0, 0, 1, 0x41];
        let mut out = Vec::new();
        annex_b(&sample, 4, &mut out).unwrap();
        assert_eq!(out, vec![0, 0, 0, 1, 0x65, 0xAA, 0, 0, 0, 1, 0x41]);
        assert!(annex_b(&[0, 0, 0, 9, 1], 4, &mut out).is_err());
        assert!(annex_b(&[0, 0], 4, &mut out).is_err());
    }
}
