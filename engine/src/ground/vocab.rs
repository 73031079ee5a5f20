//! Object names: what the user may ask for (English and Mandarin), what a COCO detector or an
//! open-vocabulary LLM may call it, how big it usually is, and how it feels to the hand.
//!
//! Labels are matched to a [`Concept`] by its names; a request matches an entity whose label is
//! the same concept, a narrower one ("mug" for "cup"), or — only as weak evidence — one of the
//! detector classes that stand in for it (COCO has no "thermos": it says "cup" or "bottle").

/// One kind of object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Concept {
    /// Stable key, also the English name said to the user.
    pub key: &'static str,
    /// Other English names, lower case, longest first where one contains another.
    pub en: &'static [&'static str],
    /// Mandarin names; the first is what the engine says.
    pub zh: &'static [&'static str],
    /// Broader concepts this is a kind of ("mug" is a "cup"): a request for those matches it.
    pub is_a: &'static [&'static str],
    /// COCO classes a detector reports for it when it has no exact class.
    pub proxies: &'static [&'static str],
    /// Plausible size: horizontal extent and height in metres (min, max). A prior for the
    /// measured `S_real`; generous, because LiDAR boxes of small objects are a few pixels wide.
    pub width_m: (f32, f32),
    pub height_m: (f32, f32),
    /// Generic tactile description, said when no LLM described the actual object.
    pub tactile: Tactile,
}

/// How an object feels: material, shape, texture, size and what sets it apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tactile {
    pub material: &'static str,
    pub shape: &'static str,
    pub texture: &'static str,
    pub size: &'static str,
    pub features: &'static str,
}

const fn t(material: &'static str, shape: &'static str, texture: &'static str, size: &'static str, features: &'static str) -> Tactile {
    Tactile { material, shape, texture, size, features }
}

/// The built-in knowledge base: the COCO classes found indoors plus everyday things people ask for.
pub const CONCEPTS: &[Concept] = &[
    Concept { key: "thermos cup", en: &["insulated bottle", "vacuum flask", "thermos cup", "thermos", "flask", "travel mug", "tumbler"], zh: &["保温杯", "保温瓶", "暖水杯"], is_a: &["cup", "bottle"], proxies: &["cup", "bottle", "vase"], width_m: (0.05, 0.12), height_m: (0.16, 0.38), tactile: t("metal", "tall cylinder", "smooth and cool", "about a hand tall", "a screw lid on top") },
    Concept { key: "paper cup", en: &["disposable cup", "paper cup"], zh: &["纸杯"], is_a: &["cup"], proxies: &["cup"], width_m: (0.05, 0.11), height_m: (0.06, 0.17), tactile: t("paper", "short tapered cylinder", "light, gives when squeezed", "palm sized", "open top with a rolled rim") },
    Concept { key: "mug", en: &["coffee mug", "tea mug", "mug"], zh: &["马克杯"], is_a: &["cup"], proxies: &["cup"], width_m: (0.06, 0.16), height_m: (0.06, 0.14), tactile: t("ceramic", "short cylinder", "smooth, heavy for its size", "palm sized", "a handle on one side") },
    Concept { key: "cup", en: &["cup", "glass", "teacup"], zh: &["杯子", "水杯", "茶杯"], is_a: &[], proxies: &["cup", "wine glass"], width_m: (0.04, 0.16), height_m: (0.05, 0.35), tactile: t("ceramic, glass or plastic", "cylinder open at the top", "smooth", "palm sized", "an open rim on top") },
    Concept { key: "water bottle", en: &["plastic bottle", "water bottle"], zh: &["矿泉水瓶", "水瓶"], is_a: &["bottle"], proxies: &["bottle"], width_m: (0.05, 0.11), height_m: (0.15, 0.36), tactile: t("plastic", "tall narrow cylinder", "light, crinkles when squeezed", "about a hand and a half tall", "a small screw cap") },
    Concept { key: "bottle", en: &["bottle"], zh: &["瓶子", "瓶"], is_a: &[], proxies: &["bottle"], width_m: (0.04, 0.14), height_m: (0.10, 0.40), tactile: t("plastic or glass", "tall cylinder with a narrow neck", "smooth", "about a hand and a half tall", "a cap on a narrow neck") },
    Concept { key: "wine glass", en: &["wine glass", "stemware"], zh: &["酒杯", "高脚杯"], is_a: &["cup"], proxies: &["wine glass", "cup"], width_m: (0.05, 0.11), height_m: (0.12, 0.25), tactile: t("glass", "bowl on a thin stem", "smooth, fragile", "hand tall", "a thin stem and a flat foot") },
    Concept { key: "bowl", en: &["bowl"], zh: &["碗"], is_a: &[], proxies: &["bowl"], width_m: (0.10, 0.30), height_m: (0.04, 0.14), tactile: t("ceramic or plastic", "wide round dish", "smooth", "two palms wide", "a curved rim") },
    Concept { key: "vase", en: &["vase"], zh: &["花瓶"], is_a: &[], proxies: &["vase"], width_m: (0.06, 0.35), height_m: (0.12, 0.70), tactile: t("glass or ceramic", "tall rounded vessel", "smooth", "forearm tall", "an opening at the top") },
    Concept { key: "remote control", en: &["tv remote", "remote control", "remote", "controller"], zh: &["遥控器"], is_a: &[], proxies: &["remote"], width_m: (0.03, 0.25), height_m: (0.01, 0.06), tactile: t("plastic", "flat bar", "rows of rubber buttons", "hand long", "buttons on top") },
    Concept { key: "keys", en: &["car keys", "keychain", "keys", "key"], zh: &["钥匙"], is_a: &[], proxies: &[], width_m: (0.03, 0.15), height_m: (0.005, 0.04), tactile: t("metal", "small bunch on a ring", "cool, jingles", "finger long", "a ring holding them together") },
    Concept { key: "phone", en: &["mobile phone", "cell phone", "smartphone", "iphone", "phone"], zh: &["手机"], is_a: &[], proxies: &["cell phone"], width_m: (0.06, 0.20), height_m: (0.005, 0.20), tactile: t("glass and metal", "thin flat slab", "smooth glass face", "hand sized", "buttons on the edge") },
    Concept { key: "glasses", en: &["sunglasses", "spectacles", "eyeglasses", "glasses"], zh: &["眼镜"], is_a: &[], proxies: &[], width_m: (0.08, 0.16), height_m: (0.02, 0.06), tactile: t("plastic and glass", "two lenses in a frame", "smooth lenses, thin arms", "palm wide", "folding arms") },
    Concept { key: "book", en: &["notebook", "book"], zh: &["书", "本子"], is_a: &[], proxies: &["book"], width_m: (0.10, 0.40), height_m: (0.01, 0.35), tactile: t("paper", "flat rectangular block", "paper edges, smooth cover", "two palms", "a spine on one edge") },
    Concept { key: "laptop", en: &["notebook computer", "laptop", "computer"], zh: &["笔记本电脑", "电脑"], is_a: &[], proxies: &["laptop"], width_m: (0.25, 0.45), height_m: (0.01, 0.35), tactile: t("metal or plastic", "flat hinged slab", "smooth lid, keys inside", "forearm wide", "a hinge along the back") },
    Concept { key: "keyboard", en: &["keyboard"], zh: &["键盘"], is_a: &[], proxies: &["keyboard"], width_m: (0.25, 0.50), height_m: (0.01, 0.05), tactile: t("plastic", "long flat board", "rows of keys", "forearm long", "keys on top") },
    Concept { key: "mouse", en: &["computer mouse", "mouse"], zh: &["鼠标"], is_a: &[], proxies: &["mouse"], width_m: (0.05, 0.13), height_m: (0.02, 0.05), tactile: t("plastic", "rounded hump", "smooth, two buttons", "palm sized", "a scroll wheel") },
    Concept { key: "scissors", en: &["scissors"], zh: &["剪刀"], is_a: &[], proxies: &["scissors"], width_m: (0.08, 0.25), height_m: (0.005, 0.03), tactile: t("metal and plastic", "two blades with finger loops", "cool blades", "hand long", "finger loops") },
    Concept { key: "bag", en: &["backpack", "handbag", "bag", "purse"], zh: &["包", "背包", "手提包"], is_a: &[], proxies: &["handbag", "backpack"], width_m: (0.15, 0.60), height_m: (0.10, 0.60), tactile: t("fabric or leather", "soft pouch", "soft, with seams", "forearm sized", "straps or a handle") },
    Concept { key: "umbrella", en: &["umbrella"], zh: &["雨伞", "伞"], is_a: &[], proxies: &["umbrella"], width_m: (0.05, 1.2), height_m: (0.05, 1.0), tactile: t("fabric and metal", "long rod", "folded fabric", "arm long", "a curved handle") },
    Concept { key: "teddy bear", en: &["stuffed animal", "teddy bear", "teddy"], zh: &["泰迪熊", "玩具熊"], is_a: &[], proxies: &["teddy bear"], width_m: (0.10, 0.60), height_m: (0.10, 0.70), tactile: t("fabric", "soft figure", "furry", "forearm tall", "arms and a head") },
    Concept { key: "clock", en: &["clock"], zh: &["钟", "时钟"], is_a: &[], proxies: &["clock"], width_m: (0.10, 0.50), height_m: (0.10, 0.50), tactile: t("plastic or metal", "flat disc", "smooth face behind glass", "two palms", "a raised rim") },
    Concept { key: "potted plant", en: &["houseplant", "potted plant", "plant"], zh: &["盆栽", "植物"], is_a: &[], proxies: &["potted plant"], width_m: (0.10, 1.0), height_m: (0.10, 1.8), tactile: t("leaves and a pot", "leafy top on a pot", "soft leaves, hard pot", "varies", "soil at the top of the pot") },
    Concept { key: "tv", en: &["television", "monitor", "screen", "tv"], zh: &["电视", "显示器"], is_a: &[], proxies: &["tv"], width_m: (0.30, 2.0), height_m: (0.20, 1.2), tactile: t("glass and plastic", "large flat panel", "smooth screen", "arm wide", "a stand or wall mount") },
    Concept { key: "chair", en: &["armchair", "chair", "seat"], zh: &["椅子"], is_a: &[], proxies: &["chair"], width_m: (0.35, 1.0), height_m: (0.40, 1.3), tactile: t("wood, metal or plastic", "seat with a back", "hard seat", "waist high", "a backrest") },
    Concept { key: "sofa", en: &["couch", "sofa"], zh: &["沙发"], is_a: &[], proxies: &["couch"], width_m: (0.7, 3.0), height_m: (0.5, 1.1), tactile: t("leather or fabric", "long padded seat", "soft cushions", "several arms long", "armrests at the ends") },
    Concept { key: "table", en: &["dining table", "coffee table", "desk", "table"], zh: &["桌子", "餐桌", "书桌"], is_a: &[], proxies: &["dining table"], width_m: (0.4, 3.5), height_m: (0.3, 1.2), tactile: t("wood or metal", "flat top on legs", "smooth top", "waist high", "straight edges") },
    Concept { key: "bed", en: &["bed"], zh: &["床"], is_a: &[], proxies: &["bed"], width_m: (0.8, 2.3), height_m: (0.3, 1.2), tactile: t("fabric", "large soft platform", "soft", "knee high", "pillows at one end") },
    Concept { key: "toilet", en: &["toilet"], zh: &["马桶"], is_a: &[], proxies: &["toilet"], width_m: (0.3, 0.8), height_m: (0.3, 0.9), tactile: t("ceramic", "bowl with a seat", "smooth, cool", "knee high", "a seat and lid") },
    Concept { key: "sink", en: &["sink", "basin"], zh: &["水槽", "洗手池"], is_a: &[], proxies: &["sink"], width_m: (0.3, 1.2), height_m: (0.1, 1.0), tactile: t("ceramic or steel", "basin", "smooth, cool", "forearm wide", "a tap above it") },
    Concept { key: "refrigerator", en: &["fridge", "refrigerator"], zh: &["冰箱"], is_a: &[], proxies: &["refrigerator"], width_m: (0.5, 1.0), height_m: (0.8, 2.1), tactile: t("metal", "tall box", "smooth, cool doors", "taller than a person's chest", "door handles") },
    Concept { key: "microwave", en: &["microwave oven", "microwave"], zh: &["微波炉"], is_a: &[], proxies: &["microwave"], width_m: (0.35, 0.7), height_m: (0.2, 0.45), tactile: t("metal and glass", "box with a door", "smooth", "forearm wide", "buttons on the right") },
    Concept { key: "oven", en: &["oven", "stove"], zh: &["烤箱", "炉子"], is_a: &[], proxies: &["oven"], width_m: (0.4, 1.0), height_m: (0.3, 1.0), tactile: t("metal", "box with a door", "may be warm", "waist high", "knobs on the front") },
    Concept { key: "toaster", en: &["toaster"], zh: &["烤面包机"], is_a: &[], proxies: &["toaster"], width_m: (0.2, 0.45), height_m: (0.15, 0.3), tactile: t("metal", "small box", "smooth", "two palms", "slots on top and a lever") },
    Concept { key: "knife", en: &["knife"], zh: &["刀"], is_a: &[], proxies: &["knife"], width_m: (0.1, 0.4), height_m: (0.005, 0.04), tactile: t("metal", "flat blade on a handle", "sharp edge", "hand long", "a handle; touch only the handle") },
    Concept { key: "fork", en: &["fork"], zh: &["叉子"], is_a: &[], proxies: &["fork"], width_m: (0.1, 0.25), height_m: (0.005, 0.03), tactile: t("metal", "thin handle with tines", "cool", "hand long", "pointed tines") },
    Concept { key: "spoon", en: &["spoon"], zh: &["勺子"], is_a: &[], proxies: &["spoon"], width_m: (0.1, 0.25), height_m: (0.005, 0.04), tactile: t("metal", "thin handle with a bowl", "cool, smooth", "hand long", "a shallow bowl at the end") },
    Concept { key: "banana", en: &["banana"], zh: &["香蕉"], is_a: &[], proxies: &["banana"], width_m: (0.1, 0.25), height_m: (0.03, 0.06), tactile: t("fruit", "curved", "smooth peel", "hand long", "a stem at one end") },
    Concept { key: "apple", en: &["apple"], zh: &["苹果"], is_a: &[], proxies: &["apple", "orange"], width_m: (0.05, 0.12), height_m: (0.05, 0.12), tactile: t("fruit", "round", "smooth, firm", "palm sized", "a small stem") },
    Concept { key: "orange", en: &["orange"], zh: &["橙子", "橘子"], is_a: &[], proxies: &["orange", "apple"], width_m: (0.05, 0.12), height_m: (0.05, 0.12), tactile: t("fruit", "round", "dimpled peel", "palm sized", "slightly bumpy skin") },
    Concept { key: "hair drier", en: &["hair dryer", "hair drier", "blow dryer"], zh: &["吹风机"], is_a: &[], proxies: &["hair drier"], width_m: (0.1, 0.35), height_m: (0.1, 0.3), tactile: t("plastic", "nozzle on a handle", "smooth", "forearm long", "a cord and a switch") },
    Concept { key: "toothbrush", en: &["toothbrush"], zh: &["牙刷"], is_a: &[], proxies: &["toothbrush"], width_m: (0.1, 0.25), height_m: (0.01, 0.04), tactile: t("plastic", "thin handle", "bristles at one end", "hand long", "soft bristles") },
    Concept { key: "sports ball", en: &["sports ball", "ball"], zh: &["球"], is_a: &[], proxies: &["sports ball"], width_m: (0.04, 0.35), height_m: (0.04, 0.35), tactile: t("rubber or leather", "sphere", "smooth or seamed", "varies", "round all over") },
    Concept { key: "bench", en: &["bench"], zh: &["长椅", "长凳"], is_a: &[], proxies: &["bench"], width_m: (0.8, 3.0), height_m: (0.35, 1.0), tactile: t("wood or metal", "long seat", "hard", "knee high", "a long flat seat") },
    Concept { key: "suitcase", en: &["luggage", "suitcase"], zh: &["行李箱"], is_a: &[], proxies: &["suitcase"], width_m: (0.3, 0.9), height_m: (0.4, 0.9), tactile: t("plastic or fabric", "large box", "hard shell", "knee to waist high", "a telescopic handle") },
    Concept { key: "person", en: &["person", "man", "woman", "people"], zh: &["人"], is_a: &[], proxies: &["person"], width_m: (0.3, 1.0), height_m: (0.5, 2.1), tactile: t("a person", "a person", "", "", "") },
];

/// Normalise a heard or detected label: lower case, trimmed, articles and "my" removed.
pub fn normalise(label: &str) -> String {
    let mut s = label.trim().to_lowercase();
    for article in ["the ", "a ", "an ", "my ", "some "] {
        if let Some(rest) = s.strip_prefix(article) {
            s = rest.trim().to_string();
        }
    }
    let s = s.trim_start_matches("我的").trim_start_matches('的');
    s.trim_matches(|c: char| c.is_ascii_punctuation() || c.is_whitespace()).to_string()
}

/// The concept a label names: an exact name first, then the longest name that appears as whole
/// words inside it ("stainless steel thermos" is a thermos cup).
pub fn concept_of(label: &str) -> Option<&'static Concept> {
    let s = normalise(label);
    if s.is_empty() {
        return None;
    }
    let exact = CONCEPTS.iter().find(|c| c.key == s || c.en.contains(&s.as_str()) || c.zh.contains(&s.as_str()));
    if exact.is_some() {
        return exact;
    }
    let mut best: Option<(&'static Concept, usize)> = None;
    for c in CONCEPTS {
        for name in c.en.iter().chain(std::iter::once(&c.key)) {
            if contains_words(&s, name) && best.is_none_or(|(_, len)| name.len() > len) {
                best = Some((c, name.len()));
            }
        }
        for name in c.zh {
            if s.contains(name) && best.is_none_or(|(_, len)| name.len() > len) {
                best = Some((c, name.len()));
            }
        }
    }
    best.map(|(c, _)| c)
}

fn contains_words(haystack: &str, needle: &str) -> bool {
    haystack.split(|c: char| !c.is_alphanumeric()).collect::<Vec<_>>().windows(needle.split(' ').count()).any(|w| w.join(" ") == needle)
}

/// A label's key for voting: its concept's key, or the normalised text when no concept knows it.
pub fn label_key(label: &str) -> String {
    concept_of(label).map_or_else(|| normalise(label), |c| c.key.to_string())
}

/// What the user asked for, resolved once.
#[derive(Debug, Clone, PartialEq)]
pub struct Wanted {
    /// As heard ("保温杯", "thermos"): what the engine says back.
    pub spoken: String,
    pub key: String,
    pub concept: Option<&'static Concept>,
}

/// How well an entity label answers a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Match {
    None,
    /// A detector class that stands in for the wanted thing (weak: a "cup" may be a thermos).
    Proxy,
    /// The same thing or a narrower kind of it.
    Exact,
}

impl Wanted {
    pub fn new(spoken: &str) -> Wanted {
        let concept = concept_of(spoken);
        Wanted { spoken: spoken.trim().to_string(), key: concept.map_or_else(|| normalise(spoken), |c| c.key.to_string()), concept }
    }

    /// How a label key (from [`label_key`]) answers this request.
    pub fn matches(&self, key: &str) -> Match {
        if key == self.key {
            return Match::Exact;
        }
        let label = CONCEPTS.iter().find(|c| c.key == key);
        if label.is_some_and(|c| c.is_a.contains(&self.key.as_str())) {
            return Match::Exact;
        }
        match self.concept {
            Some(c) if c.proxies.contains(&key) => Match::Proxy,
            // Unknown words: the label contains the request or the other way round.
            None if !self.key.is_empty() && (key.contains(&self.key) || self.key.contains(key)) && !key.is_empty() => Match::Exact,
            _ => Match::None,
        }
    }

    /// Whether a measured box (horizontal extent, height) fits what is wanted. Unknown things fit.
    /// The prior is widened by `slack` (0.3 = 30 %) for measurement error.
    pub fn size_fits(&self, width_m: f32, height_m: f32, slack: f32) -> bool {
        let Some(c) = self.concept else { return true };
        let fits = |v: f32, (lo, hi): (f32, f32)| v >= lo * (1.0 - slack) && v <= hi * (1.0 + slack);
        fits(width_m, c.width_m) && fits(height_m, c.height_m)
    }

    /// As [`Self::size_fits`] for a box whose height was cut (by the image border): the height
    /// seen is a lower bound, so only its upper limit is checked.
    pub fn size_fits_cut(&self, width_m: f32, height_seen_m: f32, slack: f32) -> bool {
        let Some(c) = self.concept else { return true };
        self.size_fits(width_m, c.height_m.0, slack) && height_seen_m <= c.height_m.1 * (1.0 + slack)
    }
}

/// The Mandarin name of a label when the knowledge base has one.
pub fn zh_name(label: &str) -> Option<&'static str> {
    concept_of(label).and_then(|c| c.zh.first().copied())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_resolve_to_concepts() {
        assert_eq!(concept_of("Thermos").map(|c| c.key), Some("thermos cup"));
        assert_eq!(concept_of("stainless steel thermos cup").map(|c| c.key), Some("thermos cup"));
        assert_eq!(concept_of("保温杯").map(|c| c.key), Some("thermos cup"));
        assert_eq!(concept_of("the coffee mug").map(|c| c.key), Some("mug"));
        assert_eq!(concept_of("cell phone").map(|c| c.key), Some("phone"));
        assert_eq!(concept_of("dining table").map(|c| c.key), Some("table"));
        assert_eq!(concept_of("glass"), concept_of("cup"));
        assert_eq!(concept_of("something odd"), None);
        assert_eq!(concept_of(""), None);
    }

    #[test]
    fn requests_match_exact_narrower_and_proxy_labels() {
        let thermos = Wanted::new("thermos cup");
        assert_eq!(thermos.matches("thermos cup"), Match::Exact);
        assert_eq!(thermos.matches(&label_key("cup")), Match::Proxy);
        assert_eq!(thermos.matches(&label_key("bottle")), Match::Proxy);
        assert_eq!(thermos.matches(&label_key("water bottle")), Match::None);
        assert_eq!(thermos.matches(&label_key("chair")), Match::None);
        let cup = Wanted::new("cup");
        assert_eq!(cup.matches(&label_key("coffee mug")), Match::Exact);
        assert_eq!(cup.matches(&label_key("thermos")), Match::Exact);
        let zh = Wanted::new("保温杯");
        assert_eq!(zh.key, "thermos cup");
        assert_eq!(zh.spoken, "保温杯");
        let unknown = Wanted::new("red widget");
        assert_eq!(unknown.matches("red widget"), Match::Exact);
        assert_eq!(unknown.matches("widget"), Match::Exact);
        assert_eq!(unknown.matches("cup"), Match::None);
    }

    #[test]
    fn size_priors_reject_implausible_boxes() {
        let thermos = Wanted::new("thermos");
        assert!(thermos.size_fits(0.075, 0.20, 0.3));
        assert!(!thermos.size_fits(0.08, 0.10, 0.2), "a mug-sized box is not a thermos");
        assert!(!thermos.size_fits(0.30, 0.20, 0.3), "a 30 cm wide cup is implausible");
        assert!(Wanted::new("red widget").size_fits(5.0, 5.0, 0.0));
        assert!(thermos.size_fits_cut(0.07, 0.08, 0.3), "the top of a thermos cut by the picture's edge may be a thermos");
        assert!(!thermos.size_fits_cut(0.30, 0.08, 0.3) && !thermos.size_fits_cut(0.07, 0.60, 0.3));
    }

    #[test]
    fn knowledge_base_covers_required_objects() {
        for name in ["thermos", "mug", "remote control", "keys", "phone", "glasses", "cup", "bottle", "book", "laptop", "chair"] {
            let c = concept_of(name).unwrap_or_else(|| panic!("{name} missing"));
            assert!(!c.tactile.material.is_empty() && !c.zh.is_empty(), "{name}");
            assert!(c.width_m.0 < c.width_m.1 && c.height_m.0 < c.height_m.1, "{name}");
        }
    }
}
