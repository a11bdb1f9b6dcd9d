//! RGB frames to MP4 (H.264, OpenH264's encoder).

use super::{Video, video_error};
use crate::EnvError;
use openh264::OpenH264API;
use openh264::encoder::{Encoder, EncoderConfig, FrameRate, FrameType, RateControlMode};
use openh264::formats::{RgbSliceU8, YUVBuffer};
use std::path::Path;

/// MP4 time units per second of the video track (the usual 90 kHz clock).
const TIMESCALE: u32 = 90_000;

pub(super) fn write(video: &Video, path: &Path, fps: u32) -> Result<(), EnvError> {
    let err = |e: &dyn std::fmt::Display| video_error(path, e);
    if video.frames.is_empty()
        || !video.width.is_multiple_of(2)
        || !video.height.is_multiple_of(2)
        || fps == 0
    {
        return Err(err(&format!(
            "cannot encode {} frames of {}x{} at {fps} fps: need at least one frame, even sizes and fps > 0",
            video.frames.len(),
            video.width,
            video.height
        )));
    }
    let config = EncoderConfig::new()
        .skip_frames(false)
        .max_frame_rate(FrameRate::from_hz(fps as f32))
        .rate_control_mode(RateControlMode::Off);
    let mut encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
        .map_err(|e| err(&format!("cannot start the H.264 encoder: {e}")))?;
    let (mut sps, mut pps) = (None, None);
    let mut samples = Vec::with_capacity(video.frames.len());
    for (i, frame) in video.frames.iter().enumerate() {
        if frame.len() != video.width * video.height * 3 {
            return Err(err(&format!(
                "frame {i} has {} bytes, expected {}",
                frame.len(),
                video.width * video.height * 3
            )));
        }
        let yuv = YUVBuffer::from_rgb8_source(RgbSliceU8::new(frame, (video.width, video.height)));
        let stream = encoder
            .encode(&yuv)
            .map_err(|e| err(&format!("frame {i} does not encode: {e}")))?;
        let sync = matches!(stream.frame_type(), FrameType::IDR | FrameType::I);
        let mut sample = Vec::new();
        for l in 0..stream.num_layers() {
            let Some(layer) = stream.layer(l) else {
                continue;
            };
            for n in 0..layer.nal_count() {
                let Some(nal) = layer.nal_unit(n) else {
                    continue;
                };
                let nal = strip_start_code(nal);
                match nal.first().map(|b| b & 0x1f) {
                    Some(7) => sps = sps.or_else(|| Some(nal.to_vec())),
                    Some(8) => pps = pps.or_else(|| Some(nal.to_vec())),
                    Some(_) => {
                        sample.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                        sample.extend_from_slice(nal);
                    }
                    None => {}
                }
            }
        }
        samples.push((sample, sync));
    }
    let (Some(sps), Some(pps)) = (sps, pps) else {
        return Err(err(&"the encoder wrote no parameter sets"));
    };
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mp4_config = mp4::Mp4Config {
        major_brand: (*b"isom").into(),
        minor_version: 512,
        compatible_brands: [*b"isom", *b"iso2", *b"avc1", *b"mp41"]
            .into_iter()
            .map(Into::into)
            .collect(),
        timescale: 1000,
    };
    let mut writer = mp4::Mp4Writer::write_start(std::io::BufWriter::new(file), &mp4_config)
        .map_err(|e| err(&e))?;
    writer
        .add_track(&mp4::TrackConfig {
            track_type: mp4::TrackType::Video,
            timescale: TIMESCALE,
            language: "und".into(),
            media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
                width: video.width as u16,
                height: video.height as u16,
                seq_param_set: sps,
                pic_param_set: pps,
            }),
        })
        .map_err(|e| err(&e))?;
    let duration = TIMESCALE / fps;
    for (i, (bytes, is_sync)) in samples.into_iter().enumerate() {
        let sample = mp4::Mp4Sample {
            start_time: i as u64 * duration as u64,
            duration,
            rendering_offset: 0,
            is_sync,
            bytes: bytes.into(),
        };
        writer.write_sample(1, &sample).map_err(|e| err(&e))?;
    }
    writer.write_end().map_err(|e| err(&e))?;
    use std::io::Write;
    writer.into_writer().flush().map_err(|e| err(&e))
}

/// A NAL unit without its Annex B start code (three or four bytes).
fn strip_start_code(nal: &[u8]) -> &[u8] {
    if nal.starts_with(&[0, 0, 0, 1]) {
        &nal[4..]
    } else if nal.starts_with(&[0, 0, 1]) {
        &nal[3..]
    } else {
        nal
    }
}
