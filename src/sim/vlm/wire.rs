//! The OpenAI chat-completions wire format, as much of it as a grounding request uses: reading the
//! request (text parts and one `data:image/png;base64,...` image), writing a `chat.completion` or an
//! OpenAI-style error body.

use base64::Engine;
use serde::Deserialize;
use serde_json::json;

use super::look::RgbImage;

/// The first bytes of every PNG file.
const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";
/// The first bytes of every JPEG file (SOI marker and the next marker's lead byte).
const JPEG_MAGIC: &[u8] = &[0xFF, 0xD8, 0xFF];

/// Why a request was refused (HTTP 400, `invalid_request_error`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WireError {
    #[error("the body is not a chat-completions request: {0}")]
    BadJson(String),
    #[error("the request has no messages")]
    NoMessages,
    #[error("the request carries no text (the grounding prompt with its 'Phrase: ' line)")]
    NoText,
    #[error(
        "the request carries no image: send one image_url part with a data:image/png;base64 URL"
    )]
    NoImage,
    #[error("the request carries {0} images; send exactly one face per request")]
    TooManyImages(usize),
    #[error(
        "image_url must be a data URL (data:image/png;base64,...); this server fetches nothing"
    )]
    NotDataUrl,
    #[error(
        "JPEG images are refused: send PNG (data:image/png;base64,...), because the simulated VLM \
         reads exact palette colours and JPEG compression changes them"
    )]
    Jpeg,
    #[error("the image is not a PNG ({0}); send PNG (data:image/png;base64,...)")]
    NotPng(String),
    #[error("the image's base64 does not decode: {0}")]
    BadBase64(String),
    #[error("the PNG does not decode: {0}")]
    BadPng(String),
}

impl WireError {
    /// The OpenAI-style `code` of the error body.
    pub fn code(&self) -> &'static str {
        match self {
            WireError::BadJson(_) => "invalid_json",
            WireError::NoMessages | WireError::NoText => "invalid_messages",
            WireError::NoImage | WireError::TooManyImages(_) => "invalid_image_count",
            WireError::NotDataUrl => "invalid_image_url",
            WireError::Jpeg | WireError::NotPng(_) => "unsupported_image_format",
            WireError::BadBase64(_) | WireError::BadPng(_) => "invalid_image_data",
        }
    }
}

#[derive(Deserialize)]
struct ChatRequest {
    #[serde(default)]
    model: Option<String>,
    messages: Vec<Message>,
}

#[derive(Deserialize)]
struct Message {
    #[serde(default)]
    content: Option<Content>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Content {
    Text(String),
    Parts(Vec<Part>),
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum Part {
    Text {
        text: String,
    },
    ImageUrl {
        image_url: ImageUrl,
    },
    #[serde(other)]
    Other,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ImageUrl {
    Object { url: String },
    Bare(String),
}

/// A grounding request, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundingRequest {
    /// The `model` the client named, echoed in the answer.
    pub model: Option<String>,
    /// Every text part and string content, joined with newlines.
    pub text: String,
    /// The one image, as RGB8.
    pub image: RgbImage,
}

/// Decode a `POST /v1/chat/completions` body.
pub fn parse_request(body: &[u8]) -> Result<GroundingRequest, WireError> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let req: ChatRequest =
        serde_path_to_error::deserialize(&mut de).map_err(|e| WireError::BadJson(e.to_string()))?;
    if req.messages.is_empty() {
        return Err(WireError::NoMessages);
    }
    let mut texts = Vec::new();
    let mut urls = Vec::new();
    for m in req.messages {
        match m.content {
            Some(Content::Text(t)) => texts.push(t),
            Some(Content::Parts(parts)) => {
                for p in parts {
                    match p {
                        Part::Text { text } => texts.push(text),
                        Part::ImageUrl { image_url } => urls.push(match image_url {
                            ImageUrl::Object { url } | ImageUrl::Bare(url) => url,
                        }),
                        Part::Other => {}
                    }
                }
            }
            None => {}
        }
    }
    let text = texts.join("\n");
    if text.trim().is_empty() {
        return Err(WireError::NoText);
    }
    let url = match urls.as_slice() {
        [] => return Err(WireError::NoImage),
        [one] => one,
        many => return Err(WireError::TooManyImages(many.len())),
    };
    Ok(GroundingRequest {
        model: req.model,
        text,
        image: decode_data_url(url)?,
    })
}

/// Decode `data:image/png;base64,...` into RGB8 pixels; JPEG (by media type or magic bytes) is
/// refused with an error that names PNG.
pub fn decode_data_url(url: &str) -> Result<RgbImage, WireError> {
    let rest = url.strip_prefix("data:").ok_or(WireError::NotDataUrl)?;
    let (meta, data) = rest.split_once(',').ok_or(WireError::NotDataUrl)?;
    let media = meta.split(';').next().unwrap_or("").to_ascii_lowercase();
    if matches!(media.as_str(), "image/jpeg" | "image/jpg" | "image/pjpeg") {
        return Err(WireError::Jpeg);
    }
    if !meta.to_ascii_lowercase().ends_with(";base64") {
        return Err(WireError::BadBase64("the data URL is not base64".into()));
    }
    let compact: String = data.chars().filter(|c| !c.is_ascii_whitespace()).collect();
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(compact.as_bytes())
        .map_err(|e| WireError::BadBase64(e.to_string()))?;
    if bytes.starts_with(JPEG_MAGIC) {
        return Err(WireError::Jpeg);
    }
    if !bytes.starts_with(PNG_MAGIC) {
        return Err(WireError::NotPng(format!(
            "media type '{media}', first bytes {:02x?}",
            &bytes[..bytes.len().min(8)]
        )));
    }
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| WireError::BadPng(e.to_string()))?
        .to_rgb8();
    Ok(RgbImage {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    })
}

/// A `chat.completion` object whose message content is `content`. No wall clock: `created` is 0 and
/// the id is derived from the request's seed, so answers are byte-identical.
pub fn completion_body(id: u64, model: &str, content: &str) -> String {
    json!({
        "id": format!("chatcmpl-sim-{id:016x}"),
        "object": "chat.completion",
        "created": 0,
        "model": model,
        "system_fingerprint": "sim-vlm",
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": content},
            "logprobs": null,
            "finish_reason": "stop"
        }],
        "usage": {
            "prompt_tokens": 0,
            "completion_tokens": content.len().div_ceil(4),
            "total_tokens": content.len().div_ceil(4)
        }
    })
    .to_string()
}

/// An OpenAI-style error body.
pub fn error_body(message: &str, kind: &str, code: &str) -> String {
    json!({"error": {"message": message, "type": kind, "param": null, "code": code}}).to_string()
}

/// Encode RGB8 pixels as a PNG data URL (what a client sends).
pub fn png_data_url(image: &RgbImage) -> Result<String, image::ImageError> {
    let mut png = Vec::new();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut png),
        &image.rgb,
        image.width,
        image.height,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> RgbImage {
        RgbImage {
            width: 2,
            height: 2,
            rgb: vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
        }
    }

    fn body(url: &str) -> String {
        json!({"model": "m", "messages": [
            {"role": "system", "content": "be terse"},
            {"role": "user", "content": [
                {"type": "text", "text": "find it\nPhrase: the chair"},
                {"type": "image_url", "image_url": {"url": url, "detail": "high"}}
            ]}
        ]})
        .to_string()
    }

    #[test]
    fn png_round_trips_through_a_request() {
        let url = png_data_url(&tiny()).unwrap_or_default();
        let r = parse_request(body(&url).as_bytes());
        let r = r.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.image, tiny());
        assert_eq!(
            crate::contract::vlm::phrase_of_prompt(&r.text),
            Some("the chair")
        );
        assert_eq!(r.model.as_deref(), Some("m"));
    }

    #[test]
    fn jpeg_and_garbage_are_refused() {
        let jpeg = base64::engine::general_purpose::STANDARD.encode([0xFF, 0xD8, 0xFF, 0xE0, 0, 0]);
        // Named as PNG but JPEG bytes: the magic decides.
        let e = parse_request(body(&format!("data:image/png;base64,{jpeg}")).as_bytes());
        assert_eq!(e, Err(WireError::Jpeg));
        let e = parse_request(body("data:image/jpeg;base64,AAAA").as_bytes());
        assert_eq!(e, Err(WireError::Jpeg));
        assert!(WireError::Jpeg.to_string().contains("PNG"));
        assert!(matches!(
            parse_request(body("https://example.com/x.png").as_bytes()),
            Err(WireError::NotDataUrl)
        ));
        assert!(matches!(
            parse_request(b"not json"),
            Err(WireError::BadJson(_))
        ));
        assert!(matches!(
            parse_request(br#"{"messages": []}"#),
            Err(WireError::NoMessages)
        ));
        assert!(matches!(
            parse_request(br#"{"messages": [{"role": "user", "content": "Phrase: chair"}]}"#),
            Err(WireError::NoImage)
        ));
    }
}
